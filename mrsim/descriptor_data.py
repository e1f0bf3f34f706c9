"""Moved to :mod:`mrsim.data.synth.patch_pairs` (issue 14); this name keeps old imports working."""

from mrsim.data.synth.patch_pairs import (  # noqa: F401
    TRAINING_WORLD_SEED_OFFSET,
    correspondences,
    look_rotation,
    random_view_pair,
    world_patch_pairs,
)
