# experiments/paper.yaml as run in session 2: three seeds, every row but +HyNet (hynet64's
# FRN layers make it ~4.5x slower to describe than HardNet-64 on this CPU: ~1.6 s per 500
# patches, ~1.5 h of extraction for MH1-3 at 7 Hz on a 2-core machine). 5 x 4 x 3 = 60 runs.
#   mrsim sweep experiments/paper_nohynet.yaml --out results/paper
#   mrsim plot results/paper --tables --out experiments/results/paper
name: paper_nohynet
description: the paper's RMSE and bandwidth tables (SR MH1-3, MR MH1-3), without the HyNet row
base: ../scenarios/mh123.yaml
set:
  link: unlimited
  downlink: unlimited
runs:
  - {descriptor: brief256}
  - {descriptor: hardnet64}
  - {descriptor: sosnet64}
  - {descriptor: student64}
  - {label: ccm-like, descriptor: orb256, keyframe_rate: 2, features.window: 1000, features.extra: 3000}
axes:
  scenario: [../scenarios/mh1.yaml, ../scenarios/mh2.yaml, ../scenarios/mh3.yaml, ../scenarios/mh123.yaml]
  seed: [1, 2, 3]
