# The cells of experiments/strategies.yaml that issue 13's targets read, at full length:
# full and two-stage, compression none and lossless, 128 kbit/s, brief256, seeds 1-3 (12 runs).
#   mrsim sweep experiments/strategies_targets.yaml --out experiments/results/strategies_targets
#   python benchmarks/strategy_targets.py experiments/results/strategies_targets
name: strategies_targets
description: issue 13 targets - full vs two-stage, none vs lossless, 128 kbit/s, brief256, 3 seeds
base: ../scenarios/mh123.yaml
set:
  descriptor: brief256
axes:
  strategy: [full, two-stage]
  compression: [none, lossless]
  link: [128kbps]
  seed: [1, 2, 3]
