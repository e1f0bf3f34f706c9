# The cut of experiments/strategies.yaml that was run on the shared 2-core machine (issue 13's
# first session): brief256 only, seed 1, 128 kbit/s and unlimited uplinks, the first 60 s of
# every sequence. 3 x 3 x 2 = 18 runs (the unlimited ones bound what any strategy can reach).
#   mrsim sweep experiments/strategies_reduced.yaml --out /tmp/exchange/strategies_reduced
#   python benchmarks/strategy_targets.py /tmp/exchange/strategies_reduced
name: strategies_reduced
description: exchange strategy x compression x uplink on mh123 (brief256, seed 1, 60 s)
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
  descriptor: brief256
  duration_s: 60
axes:
  strategy: [full, two-stage, adaptive]
  compression: [none, lossless, quantised]
  link: [128kbps, unlimited]
  seed: [1]
