"""Decoder of the arrays of version-2 compressed keyframe messages (the first ``lossless`` /
``quantised`` packing, written before message version 3). Nothing encodes it any more; messages
recorded with it still decode.

Version 2: the arrays (keypoints, 3D points, descriptors) one after the other, float32 arrays
byte-shuffled (``quantised``: keypoints uint16 at 1/8 px, 3D points int16 at 1 mm, float
descriptors float16), in one Zstandard frame.
"""

from __future__ import annotations

import numpy as np

from mrsim.compression import KEYPOINT_STEP_PX, POINT_STEP_M, unshuffle, zstd_decompress


def unpack_arrays_v2(data: bytes, n: int, n_window: int, desc_cols: int, binary: bool,
                     method: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = method == "quantised"
    k_dt, p_dt = ("<u2", "<i2") if q else ("<f4", "<f4")
    d_dt = np.uint8 if binary else ("<f2" if q else "<f4")
    counts = (n * 2, n_window * 3, n * desc_cols)
    dts = (np.dtype(k_dt), np.dtype(p_dt), np.dtype(d_dt))
    size = sum(c * d.itemsize for c, d in zip(counts, dts))
    raw = zstd_decompress(data, size)
    out, off = [], 0
    for c, d in zip(counts, dts):
        out.append(unshuffle(raw[off:off + c * d.itemsize], d, c))
        off += c * d.itemsize
    kps, pts, desc = out
    kps = kps.reshape(n, 2).astype(np.float32)
    pts = pts.reshape(n_window, 3).astype(np.float32)
    if q:
        kps *= np.float32(KEYPOINT_STEP_PX)
        pts *= np.float32(POINT_STEP_M)
    desc = desc.reshape(n, desc_cols)
    return kps, pts, desc if binary else desc.astype(np.float32)
