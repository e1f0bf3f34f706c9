# The brief256 half of experiments/strategies_targets.yaml (same run ids): full and two-stage,
# compression none and lossless, 128 kbit/s, full length, seeds 1-3 (12 runs): what issue 13's
# second session re-ran after the version-3 codec and the two-stage verification change.
#   mrsim sweep experiments/strategies_targets_brief256.yaml --out /tmp/exchange/targets_v3
#   python benchmarks/strategy_targets.py /tmp/exchange/targets_v3
name: strategies_targets_brief256
description: issue 13 targets, brief256 - full vs two-stage, none vs lossless, 128 kbit/s, 3 seeds
base: ../scenarios/mh123.yaml
set:
  descriptor: brief256
axes:
  strategy: [full, two-stage]
  compression: [none, lossless]
  link: [128kbps]
  seed: [1, 2, 3]
