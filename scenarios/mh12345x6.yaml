# Thirty robots: the MH_01..MH_05 stand-ins six times, each team of five starting 4 s after
# the previous one. The 30-robot point of the scaling benchmark (benchmarks/bench_scaling.py).
name: mh12345x6
seed: 0
descriptor: brief256
keyframes: {policy: rate, rate_hz: 7}
robots:
  - {name: t0mh1, source: "synthetic:MH_01", start_offset_s: 0}
  - {name: t0mh2, source: "synthetic:MH_02", start_offset_s: 0}
  - {name: t0mh3, source: "synthetic:MH_03", start_offset_s: 0}
  - {name: t0mh4, source: "synthetic:MH_04", start_offset_s: 0}
  - {name: t0mh5, source: "synthetic:MH_05", start_offset_s: 0}
  - {name: t1mh1, source: "synthetic:MH_01", start_offset_s: 4}
  - {name: t1mh2, source: "synthetic:MH_02", start_offset_s: 4}
  - {name: t1mh3, source: "synthetic:MH_03", start_offset_s: 4}
  - {name: t1mh4, source: "synthetic:MH_04", start_offset_s: 4}
  - {name: t1mh5, source: "synthetic:MH_05", start_offset_s: 4}
  - {name: t2mh1, source: "synthetic:MH_01", start_offset_s: 8}
  - {name: t2mh2, source: "synthetic:MH_02", start_offset_s: 8}
  - {name: t2mh3, source: "synthetic:MH_03", start_offset_s: 8}
  - {name: t2mh4, source: "synthetic:MH_04", start_offset_s: 8}
  - {name: t2mh5, source: "synthetic:MH_05", start_offset_s: 8}
  - {name: t3mh1, source: "synthetic:MH_01", start_offset_s: 12}
  - {name: t3mh2, source: "synthetic:MH_02", start_offset_s: 12}
  - {name: t3mh3, source: "synthetic:MH_03", start_offset_s: 12}
  - {name: t3mh4, source: "synthetic:MH_04", start_offset_s: 12}
  - {name: t3mh5, source: "synthetic:MH_05", start_offset_s: 12}
  - {name: t4mh1, source: "synthetic:MH_01", start_offset_s: 16}
  - {name: t4mh2, source: "synthetic:MH_02", start_offset_s: 16}
  - {name: t4mh3, source: "synthetic:MH_03", start_offset_s: 16}
  - {name: t4mh4, source: "synthetic:MH_04", start_offset_s: 16}
  - {name: t4mh5, source: "synthetic:MH_05", start_offset_s: 16}
  - {name: t5mh1, source: "synthetic:MH_01", start_offset_s: 20}
  - {name: t5mh2, source: "synthetic:MH_02", start_offset_s: 20}
  - {name: t5mh3, source: "synthetic:MH_03", start_offset_s: 20}
  - {name: t5mh4, source: "synthetic:MH_04", start_offset_s: 20}
  - {name: t5mh5, source: "synthetic:MH_05", start_offset_s: 20}
