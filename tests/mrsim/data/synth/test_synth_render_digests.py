"""Rendered frames stay bit-identical through renderer speed-ups: digests of a few frames (cam0
image, cam0 depth, cam1 image) in every appearance, recorded with the renderer of b599f1f, before
the issue-11 item-6 speed work. ``benchmarks/bench_render.py --check`` checks many more."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from mrsim.data.synth.frame_digest import frame_digest, frame_digests, spread_frames

# library versions the digests were made with (other versions may draw textures differently)
_VERSIONS = ("5.1.0", "2.4.6", "0.26.0")
_PINNED = {  # (appearance, sequence): {frame: digest}, frames from bench_render --check's set
    ("easy", "MH_01"): {574: "d72acb952e1b7df463422b65", 2106: "fc62211cf8f6990da3c74a58",
                        3638: "a8037ba72452cc9f8ecf4442"},
    ("euroc", "MH_03"): {415: "9a25b9a5e8376e681ab1f6c9", 1522: "bcf8020d88541de7c98b8704",
                         2630: "ef8e0088f80c7a929e3f4bb9"},
    ("hard", "MH_05"): {350: "a27763a552f9e470cecbd040", 1285: "7b04a118d2ee7df952e66cb5",
                        2220: "475fe20764d43906ca35fe5a"},
}


@pytest.fixture(autouse=True)
def _no_frame_cache(monkeypatch):
    monkeypatch.setenv("MRSIM_FRAME_CACHE_MB", "0")


@pytest.mark.parametrize(("appearance", "sequence"), list(_PINNED))
def test_frames_match_the_digests_recorded_before_the_speed_work(appearance, sequence):
    import skimage

    if (cv2.__version__, np.__version__, skimage.__version__) != _VERSIONS:
        pytest.skip(f"digests made with OpenCV/NumPy/scikit-image {'/'.join(_VERSIONS)}")
    pinned = _PINNED[(appearance, sequence)]
    assert frame_digests(appearance, sequence, pinned) == pinned


def test_digest_sees_one_changed_pixel_and_frames_are_spread():
    from mrsim.data.synth import make_sequence

    seq = make_sequence("MH_01", seed=0, duration_s=2.0, appearance="easy")
    assert frame_digest(seq, 5) == frame_digest(seq, 5)  # rendered afresh, same bytes
    assert frame_digest(seq, 5) != frame_digest(seq, 6)
    real_image = seq.image

    def image_with_one_pixel_changed(index, cam=0):
        out = real_image(index, cam).copy()
        out[100, 200] ^= 1
        return out

    seq.image = image_with_one_pixel_changed
    assert frame_digest(seq, 5) != frame_digests("easy", "MH_01", [5])[5]
    assert spread_frames(41, 5) == [0, 10, 20, 30, 40]
    assert spread_frames(3, 20) == [0, 1, 2]
