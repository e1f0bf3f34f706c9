# The seed paper's two SLAM tables (RMSE; keyframe frequency and bandwidth), reproduced:
# single-robot runs on MH1, MH2, MH3 and the three-robot run on MH1-3, one row per descriptor,
# at the paper's 7 Hz keyframes over unlimited links.
#   mrsim sweep experiments/paper.yaml --out experiments/results/paper
#   mrsim plot experiments/results/paper --tables
# Rows: brief256 stands in for MR-VINS (VINS-Mono's BRIEF), hardnet64, sosnet64 and hynet64 for
# +HardNet, +SOSNet and +HyNet, student64 for +Ours (the distilled 64-bit student). The ccm-like row is an emulated CCM-SLAM-like traffic
# profile, not CCM-SLAM itself: ORB keyframes at 2 Hz carrying many more features with map points
# (1000 x 2D+3D+descriptor, 52 B each, plus up to 3000 x 2D+descriptor, 40 B each: up to ~172 kB
# per keyframe, i.e. ~345 kB/s at 2 Hz, near the paper's 350 "kb/s" read as kB/s). Corners may
# lie 2 px apart (default 10 px) so that the frames yield that many (ORB-SLAM-style extractors
# find 1,000-2,000 per pyramid); the table shows what the runs actually sent.
name: paper
description: the paper's RMSE and bandwidth tables (SR MH1-3, MR MH1-3)
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
  link: unlimited
  downlink: unlimited
runs:
  - {descriptor: brief256}
  - {descriptor: hardnet64}
  - {descriptor: sosnet64}
  - {descriptor: hynet64}
  - {descriptor: student64}
  - {label: ccm-like, descriptor: orb256, keyframe_rate: 2, features.window: 1000, features.extra: 3000,
     features.min_distance_px: 2}
axes:
  scenario: [../scenarios/mh1.yaml, ../scenarios/mh2.yaml, ../scenarios/mh3.yaml, ../scenarios/mh123.yaml]
  seed: [1, 2, 3]
