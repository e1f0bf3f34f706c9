# Distillation ablation, arm (a): the student with the basic loss only,
# L_basic = L_T + alpha_B * L_B. Identical to arm (b) (student64-distill-*.yaml) in everything
# but the loss: architecture, data (data_seed 1, no world pairs), steps, batch, Adam, schedule,
# and the seeds the ablation driver sets (python -m descriptors.ablation, seeds 11 12 13).
name: abl-basic
arch: student
descriptor_dims: 64
loss: basic
binary: true
steps: 800  # common budget: 1,500 steps took ~37 min per run at load 12-14 (measured); see README
batch_size: 128
lr: 0.01
lr_schedule: linear
seed: 11
data_seed: 1
synthetic_world_pairs: 0  # the old hall's textures hold crops of motorcycle_left (train/test rule)
loss_weights:
  alpha_b: 0.1
summary: "Ablation arm (a): student, basic loss only."
