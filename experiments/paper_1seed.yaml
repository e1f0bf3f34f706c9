# experiments/paper.yaml as run in the first session: one seed, and without the HardNet, SOSNet
# and HyNet rows (each costs ~1.3 s of one CPU core per keyframe, over an hour of feature
# extraction for MH1-3 at 7 Hz on a 2-core machine). 3 x 4 = 12 runs.
#   mrsim sweep experiments/paper_1seed.yaml --out results/paper_1seed
#   mrsim plot results/paper_1seed --tables --out experiments/results/paper
name: paper_1seed
description: the paper's RMSE and bandwidth tables (SR MH1-3, MR MH1-3), seed 1
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
  world.appearance: easy  # the world the committed results were made in (before the calibrated world)
  link: unlimited
  downlink: unlimited
runs:
  - {descriptor: brief256}
  - {descriptor: student64}
  - {label: ccm-like, descriptor: orb256, keyframe_rate: 2, features.window: 1000, features.extra: 3000}
axes:
  scenario: [../scenarios/mh1.yaml, ../scenarios/mh2.yaml, ../scenarios/mh3.yaml, ../scenarios/mh123.yaml]
  seed: [1]
