# The cut of experiments/strategies_rendezvous.yaml that was run on the shared 2-core machine:
# the three strategies, compression none, brief256, seed 1, full length (3 runs).
name: strategies_rendezvous_reduced
description: rendezvous windows, the three strategies (brief256, seed 1)
base: ../scenarios/mh123.yaml
set:
  descriptor: brief256
  network.uplink: 1Mbps,20ms,rendezvous=experiments/rendezvous_mh123.csv
  network.downlink: 1Mbps,20ms,rendezvous=experiments/rendezvous_mh123.csv
  send.policy: drop-oldest
  send.max_backlog: 50
axes:
  strategy: [full, two-stage, adaptive]
  seed: [1]
