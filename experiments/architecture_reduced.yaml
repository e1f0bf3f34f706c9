# The cut of experiments/architecture.yaml run on the shared 2-core machine (issue 18's first
# session): every point and both descriptors at full length, seed 1 only (11 x 2 = 22 runs; the
# full study, 3 seeds, is re-made later on the fast code).
#   mrsim sweep experiments/architecture_reduced.yaml --out experiments/results/architecture_reduced
name: architecture_reduced
description: centralised vs decentralised (mesh range x capacity) x descriptor, mh123, seed 1
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
axes:
  descriptor: [brief256, student64]
  seed: [1]
runs:
  - {label: central-256k, architecture: centralised, uplink: "256kbps,2ms", downlink: "256kbps,2ms"}
  - {label: central-2M, architecture: centralised, uplink: "2Mbps,2ms", downlink: "2Mbps,2ms"}
  # the decentralised robots verify by request/answer (as the two-stage exchange): centralised
  # two-stage separates what the architecture costs from what the exchange costs
  - {label: central-2stage-256k, architecture: centralised, strategy: two-stage, uplink: "256kbps,2ms", downlink: "256kbps,2ms"}
  - {label: central-2stage-2M, architecture: centralised, strategy: two-stage, uplink: "2Mbps,2ms", downlink: "2Mbps,2ms"}
  - {label: mesh-3m-256k, architecture: decentralised, mesh.link: "256kbps,2ms,reliable", mesh.range_m: 3}
  - {label: mesh-6m-256k, architecture: decentralised, mesh.link: "256kbps,2ms,reliable", mesh.range_m: 6}
  - {label: mesh-12m-256k, architecture: decentralised, mesh.link: "256kbps,2ms,reliable", mesh.range_m: 12}
  - {label: mesh-3m-2M, architecture: decentralised, mesh.link: "2Mbps,2ms,reliable", mesh.range_m: 3}
  - {label: mesh-6m-2M, architecture: decentralised, mesh.link: "2Mbps,2ms,reliable", mesh.range_m: 6}
  - {label: mesh-12m-2M, architecture: decentralised, mesh.link: "2Mbps,2ms,reliable", mesh.range_m: 12}
  # distance-dependent 802.11g (-10 dBm, exponent 5): up to 27 Mbit/s, out of range at ~4.3 m
  - {label: mesh-wifi, architecture: decentralised, mesh.link: "pathloss=wifi-80211g:tx-power=-10:exponent=5,2ms,reliable:retries=7:rto-init=20ms:rto-min=10ms:rto-max=100ms", mesh.range_m: null}
