"""stride: every k-th camera frame a keyframe, k = round(camera rate / keyframes.rate_hz)."""

from __future__ import annotations

import numpy as np


def stride_keyframes(frames, spec) -> np.ndarray:
    n = len(frames.t_s)
    if n < 2:
        return np.ones(n, dtype=bool)
    camera_hz = 1.0 / float(np.median(np.diff(frames.t_s)))
    k = max(1, int(round(camera_hz / spec.rate_hz)))
    return np.arange(n) % k == 0
