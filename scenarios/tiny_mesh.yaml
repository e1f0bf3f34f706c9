name: tiny_mesh
seed: 0
descriptor: brief256
duration_s: 20
features: {window: 150, extra: 500}
keyframes: {policy: rate, rate_hz: 4}
architecture: decentralised
mesh: {link: "2Mbps,2ms", range_m: 5}
robots:
  - {name: r1, source: "synthetic:MH_01"}
  - {name: r2, source: "synthetic:MH_02"}
