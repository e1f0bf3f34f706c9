# Issue 12 item 3: this arm of descriptors/configs/ablation/ (same file name) plus 16,000 patch
# pairs recorded in the procedural training hall (no photographs, another layout seed, the
# calibrated hall camera): python -m mrsim.data.synth.patch_pairs --pairs 16000 --seed 1 --out F.npz,
# then python -m descriptors.ablation --config THIS --world-pairs F.npz --seeds 11 12 13 --root DIR
# Distillation ablation, arm (e): arm (d) with the longer-trained teacher128-long (issue 12 item 2:
# teacher128's network and loss, 6,000 steps instead of 600; descriptors/configs/teacher128-long.yaml),
# L_basic + beta * (L_Real + gamma * L_Bin). Identical to arm (a) (student64-basic.yaml) in everything
# but the loss: architecture, data (data_seed 1 + 16,000 training-hall pairs), steps, batch, Adam, schedule,
# and the seeds the ablation driver sets (python -m descriptors.ablation, seeds 11 12 13).
name: abl-hall-distill-fixed-teacher128-long
arch: student
descriptor_dims: 64
loss: distill
teacher: teacher128-long
binary: true
steps: 800  # common budget: 1,500 steps took ~37 min per run at load 12-14 (measured); see README
batch_size: 128
lr: 0.01
lr_schedule: linear
seed: 11
data_seed: 1
synthetic_world_pairs: 16000  # from the procedural training hall (mrsim.data.synth.patch_pairs, seed 1)
teacher_centre: true  # fault 2 mended as in arm (c): centre the teacher codes, renormalise
loss_weights:
  alpha_b: 0.1
  beta: 2.0   # the paper's weight of L_distillation
  gamma: 0.001  # weight of L_Bin (squared bits) inside L_distillation, as shipped
  bin_soft_sign_eps: 0.0  # fault 1: eps 1e-5 = a hard sign with spiky gradients; 0 -> 1/sqrt(D)
summary: "Hall-data ablation arm (e), teacher teacher128-long centred, smooth soft sign in L_Bin: the full loss L_basic + beta * (L_Real + gamma * L_Bin)."
