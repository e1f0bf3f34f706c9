# Distillation ablation, arm (c): the full loss with the two faults found in arm (b) mended,
# L_basic + beta * (L_Real + gamma * L_Bin). Identical to arm (a) (student64-basic.yaml) in everything
# but the loss: architecture, data (data_seed 1, no world pairs), steps, batch, Adam, schedule,
# and the seeds the ablation driver sets (python -m descriptors.ablation, seeds 11 12 13).
name: abl-distill-fixed-hardtfeat128
arch: student
descriptor_dims: 64
loss: distill
teacher: hardtfeat128
binary: true
steps: 800  # common budget: 1,500 steps took ~37 min per run at load 12-14 (measured); see README
batch_size: 128
lr: 0.01
lr_schedule: linear
seed: 11
data_seed: 1
synthetic_world_pairs: 0  # the old hall's textures hold crops of motorcycle_left (train/test rule)
teacher_centre: true  # fault 2: HardTFeat codes fill a cone (mean code norm 0.85): centre, renormalise
loss_weights:
  alpha_b: 0.1
  beta: 2.0   # the paper's weight of L_distillation
  gamma: 0.001  # weight of L_Bin (squared bits) inside L_distillation, as shipped
  bin_soft_sign_eps: 0.0  # fault 1: eps 1e-5 = a hard sign with spiky gradients; 0 -> 1/sqrt(D)
summary: "Ablation arm (c), teacher hardtfeat128 centred, smooth soft sign in L_Bin: the full loss L_basic + beta * (L_Real + gamma * L_Bin)."
