# Issue 13: how should a robot spend its link? Exchange strategy x compression x uplink x
# descriptor x seed on mh123 (three robots, MH_01..MH_03 at 7 Hz, the calibrated world).
# 3 x 3 x 6 x 2 x 3 = 324 runs; the rendezvous case is experiments/strategies_rendezvous.yaml.
# Run from the repository root:
#   mrsim sweep experiments/strategies.yaml --out experiments/results/strategies
#   python benchmarks/strategy_targets.py experiments/results/strategies
# A reduced cut that fits a shared 2-core machine: experiments/strategies_reduced.yaml.
name: strategies
description: exchange strategy x compression x uplink x descriptor x seed on mh123
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
axes:
  strategy: [full, two-stage, adaptive]
  compression: [none, lossless, quantised]
  link: [32kbps, 64kbps, 128kbps, 256kbps, 1Mbps, unlimited]
  descriptor: [brief256, student64]
  seed: [1, 2, 3]
