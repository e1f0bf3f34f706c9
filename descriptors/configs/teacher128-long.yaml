# The longer-trained teacher (issue 12): teacher128's network and loss, 10x the steps, on the
# data that obeys the train/test rule (no motorcycle_left/right, no pairs from the old hall whose
# textures hold their crops). Two threads (1.15 s a step on this 2-core machine, quiet, against
# 2.2 s on one; the thread count is part of the config, as torch's reductions may round differently):
# about 2 h. Run it in the background; it resumes from its checkpoint (every 100 steps) when started
# again with the same command:
#   nice -n 19 mrsim descriptors train --config descriptors/configs/teacher128-long.yaml \
#       --work-dir DIR --weights-dir DIR/weights --no-progress
# and `--snapshot` writes the weights of the last checkpoint so far (to evaluate before the end).
name: teacher128-long
arch: hynet
descriptor_dims: 128
loss: hynet
binary: false
steps: 6000
batch_size: 128
lr: 0.01
lr_schedule: linear
seed: 1
data_seed: 1
threads: 2
synthetic_world_pairs: 0
summary: "Teacher: HyNet-like network (7 convs, FRN + TLU), 128-D real-valued, trained 6000 steps."
