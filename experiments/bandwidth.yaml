# The headline study: how does the merged-map accuracy of three robots (MH_01..MH_03) change
# with the uplink capacity, for each descriptor and keyframe rate? 5 x 8 x 4 x 3 = 480 runs.
# The uncongested BRIEF stream is ~1.8 Mbit/s per robot at 7 Hz, so the knee lies inside the
# bandwidth range.
#   mrsim sweep experiments/bandwidth.yaml --out experiments/results/bandwidth
#   mrsim plot experiments/results/bandwidth
name: bandwidth
description: descriptor x uplink capacity x keyframe rate x seed on mh123
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
axes:
  descriptor: [brief256, orb256, sift128, hardnet64, student64]
  link: [64kbps, 128kbps, 256kbps, 512kbps, 1Mbps, 2Mbps, 4Mbps, unlimited]
  keyframe_rate: [2, 4, 7, 10]
  seed: [1, 2, 3]
