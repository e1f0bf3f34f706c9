# The cut of experiments/architecture.yaml run on the shared 2-core machine (issue 18's first
# session): brief256, seed 1, the first 60 s of mh123, five points (the full study is re-made
# later on the fast code).
#   mrsim sweep experiments/architecture_reduced.yaml --out /tmp/architecture_reduced
name: architecture_reduced
description: centralised vs decentralised, reduced (brief256, seed 1, 60 s, 5 points)
base: ../scenarios/mh123.yaml
set:
  duration_s: 60
axes:
  descriptor: [brief256]
  seed: [1]
runs:
  - {label: central-256k, architecture: centralised, uplink: "256kbps,2ms", downlink: "256kbps,2ms"}
  - {label: central-2M, architecture: centralised, uplink: "2Mbps,2ms", downlink: "2Mbps,2ms"}
  - {label: mesh-3m-2M, architecture: decentralised, mesh.link: "2Mbps,2ms,reliable", mesh.range_m: 3}
  - {label: mesh-6m-256k, architecture: decentralised, mesh.link: "256kbps,2ms,reliable", mesh.range_m: 6}
  - {label: mesh-6m-2M, architecture: decentralised, mesh.link: "2Mbps,2ms,reliable", mesh.range_m: 6}
