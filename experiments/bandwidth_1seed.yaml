# A cheaper cut of the headline study (the first session ran it): experiments/bandwidth.yaml
# with one seed and without hardnet64 (HardNet-64 adds ~1 h of feature extraction for these
# keyframe rates on mh123 on 2 cores). 4 x 8 x 4 = 128 runs.
#   mrsim sweep experiments/bandwidth_1seed.yaml --out results/bandwidth_1seed
#   mrsim plot results/bandwidth_1seed --tables --out experiments/results/bandwidth
name: bandwidth_1seed
description: descriptor x uplink capacity x keyframe rate on mh123, seed 1
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
  world.appearance: easy  # the world the committed results were made in (before the calibrated world)
axes:
  descriptor: [brief256, orb256, sift128, student64]
  link: [64kbps, 128kbps, 256kbps, 512kbps, 1Mbps, 2Mbps, 4Mbps, unlimited]
  keyframe_rate: [2, 4, 7, 10]
  seed: [1]
