# Issue 18: centralised vs decentralised teams on mh123, under the same radio capacity.
# Centralised: every robot reaches the server over its own up/downlink of that capacity (an
# ideal infrastructure: no range). Decentralised: no server; robots talk over a mesh of that
# capacity per link, only within radio range (multi-hop relaying, mrsim.decentral), and the
# lowest robot of each connected component optimises. Range 3 m: the team is apart most of the
# run; 6 m: it meets and splits a few times; 12 m: nearly always one component.
#   {centralised, decentralised} x range/capacity x {brief256, student64} x 3 seeds
#   = (4 + 6 + 1) points x 2 descriptors x 3 seeds = 66 runs
#   mrsim sweep experiments/architecture.yaml --out /tmp/architecture
name: architecture
description: centralised vs decentralised (mesh range x capacity) x descriptor x seed, mh123
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
axes:
  descriptor: [brief256, student64]
  seed: [1, 2, 3]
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
