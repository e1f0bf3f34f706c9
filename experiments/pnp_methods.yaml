# Issue 15: does PoseLib's LO-MSAC verify loops as well as OpenCV's classic RANSAC? The PoseLib
# half of experiments/bandwidth.yaml's 7 Hz rows at four capacities (60 runs); the RANSAC half is
# in experiments/results/bandwidth/ (the same scenarios and seeds; ransac, the default until
# 2026-12-22, is left out of the run id, so those rows are what `server.pnp_method: ransac` gives).
# poselib is the default now; the line below says so explicitly.
#   mrsim sweep experiments/pnp_methods.yaml --out DIR
#   python experiments/pnp_table.py DIR experiments/results/bandwidth
name: pnp_methods
description: PoseLib loop verification against the bandwidth study's RANSAC rows (mh123, 7 Hz)
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: poselib
axes:
  descriptor: [brief256, orb256, sift128, hardnet64, student64]
  link: [64kbps, 128kbps, 512kbps, unlimited]
  keyframe_rate: [7]
  seed: [1, 2, 3]
