"""Digests of rendered frames, to show that a change to the renderer left every pixel alone.

``frame_digests("euroc", "MH_01", frames)`` renders each listed frame the way the simulator asks
for it (cam0 grey + depth, then cam1 grey) and returns one short digest per frame, of the exact
bytes of the cam0 image, the cam0 depth (float32 metres, NaN where nothing is seen) and the cam1
image. ``benchmarks/bench_render.py --check`` prints and compares them; a test pins a few.
"""

from __future__ import annotations

import hashlib

import numpy as np

CHECK_APPEARANCES = ("easy", "euroc", "hard")
CHECK_SEQUENCES = ("MH_01", "MH_03", "MH_05")


def spread_frames(n_frames: int, count: int) -> list[int]:
    """``count`` frame indices spread evenly over a sequence of ``n_frames`` (first and last
    included)."""
    return np.unique(np.linspace(0, n_frames - 1, min(count, n_frames)).astype(int)).tolist()


def frame_digest(seq, index: int) -> str:
    """Digest of frame ``index``: cam0 image, cam0 depth and cam1 image, rendered afresh."""
    seq._memo.clear()  # render, never reuse a frame kept in memory
    h = hashlib.blake2b(digest_size=12)
    h.update(np.ascontiguousarray(seq.image(index, 0)).tobytes())
    h.update(np.ascontiguousarray(seq.depth(index)).tobytes())
    h.update(np.ascontiguousarray(seq.image(index, 1)).tobytes())
    return h.hexdigest()


def frame_digests(appearance: str, sequence: str, frames, seed: int = 0) -> dict[int, str]:
    """``{frame index: digest}`` for ``frames`` of the synthetic ``sequence`` under
    ``appearance`` (the frame cache should be off: ``MRSIM_FRAME_CACHE_MB=0``)."""
    from mrsim.data.synth import make_sequence

    seq = make_sequence(sequence, seed=seed, appearance=appearance)
    return {int(i): frame_digest(seq, int(i)) for i in frames}
