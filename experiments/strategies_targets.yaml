# The cells of experiments/strategies.yaml that issue 13's targets read, at full length:
# full and two-stage, compression none and lossless, 128 kbit/s, brief256 and student64, seeds
# 1-3 (24 runs).
#   mrsim sweep experiments/strategies_targets.yaml --out experiments/results/strategies_targets
#   python benchmarks/strategy_targets.py experiments/results/strategies_targets
name: strategies_targets
description: issue 13 targets - full vs two-stage, none vs lossless, 128 kbit/s, 3 seeds
base: ../scenarios/mh123.yaml
axes:
  descriptor: [brief256, student64]
  strategy: [full, two-stage]
  compression: [none, lossless]
  link: [128kbps]
  seed: [1, 2, 3]
