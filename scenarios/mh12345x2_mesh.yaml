# Ten robots as a decentralised team: the MH_01..MH_05 stand-ins twice (the second team starts
# 5 s later), no server, a 2 Mbit/s mesh with a 5 m radio range (multi-hop: robots relay for
# each other). The scale and memory test of issue 18.
name: mh12345x2_mesh
seed: 0
descriptor: brief256
keyframes: {policy: rate, rate_hz: 7}
architecture: decentralised
mesh:
  link: "2Mbps,2ms,reliable:retries=7:rto-init=20ms:rto-min=10ms:rto-max=100ms"
  range_m: 5
robots:
  - {name: t0mh1, source: "synthetic:MH_01", start_offset_s: 0}
  - {name: t0mh2, source: "synthetic:MH_02", start_offset_s: 0}
  - {name: t0mh3, source: "synthetic:MH_03", start_offset_s: 0}
  - {name: t0mh4, source: "synthetic:MH_04", start_offset_s: 0}
  - {name: t0mh5, source: "synthetic:MH_05", start_offset_s: 0}
  - {name: t1mh1, source: "synthetic:MH_01", start_offset_s: 5}
  - {name: t1mh2, source: "synthetic:MH_02", start_offset_s: 5}
  - {name: t1mh3, source: "synthetic:MH_03", start_offset_s: 5}
  - {name: t1mh4, source: "synthetic:MH_04", start_offset_s: 5}
  - {name: t1mh5, source: "synthetic:MH_05", start_offset_s: 5}
