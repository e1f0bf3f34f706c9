# Can the instrument tell descriptors apart where real conditions would? The same three robots
# (MH_01..MH_03 at 7 Hz) in the first, easy hall, the hall calibrated against real EuRoC frames
# and a harder one (darker, more blur and noise, stronger lighting changes between robots),
# over a starved and an unlimited uplink. 5 x 3 x 2 x 3 = 90 runs.
#   mrsim sweep experiments/appearance.yaml --out experiments/results/appearance
#   mrsim plot experiments/results/appearance
name: appearance
description: descriptor x world appearance x uplink x seed on mh123
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
axes:
  descriptor: [brief256, orb256, sift128, student64, hardnet64]
  world.appearance: [easy, euroc, hard]
  link: [128kbps, unlimited]
  seed: [1, 2, 3]
