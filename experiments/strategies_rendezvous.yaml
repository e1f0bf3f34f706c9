# Issue 13, the rendezvous case: each robot meets the server (1 Mbit/s, both directions) only
# in the contact windows of rendezvous_mh123.csv (20 s in every 60 s, staggered between the
# three robots); in between its link is down. What it makes meanwhile waits on the robot: the
# send policy is drop-oldest with up to 50 messages waiting (store-and-forward, bounded).
# 3 x 3 x 2 x 3 = 54 runs. Run from the repository root (the link spec names the file by a path
# relative to it):
#   mrsim sweep experiments/strategies_rendezvous.yaml --out experiments/results/strategies_rendezvous
name: strategies_rendezvous
description: exchange strategy x compression x descriptor x seed on mh123, rendezvous windows
base: ../scenarios/mh123.yaml
set:
  server.pnp_method: ransac  # the estimator the committed results were made with (until the studies are re-made)
  network.uplink: 1Mbps,20ms,rendezvous=experiments/rendezvous_mh123.csv
  network.downlink: 1Mbps,20ms,rendezvous=experiments/rendezvous_mh123.csv
  send.policy: drop-oldest
  send.max_backlog: 50
axes:
  strategy: [full, two-stage, adaptive]
  compression: [none, lossless, quantised]
  descriptor: [brief256, student64]
  seed: [1, 2, 3]
