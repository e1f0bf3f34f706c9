"""Compression of a keyframe's arrays (``exchange.compression``); pure functions on bytes.

What a keyframe carries (brief256, ~450 features): keypoints (N x 2 float32, ~18 % of the
arrays), the window features' 3D points (n_window x 3 float32, ~9 %) and descriptors (~73 %;
BRIEF bits are close to uniformly random: 252.8 bits of marginal entropy in 256, so no
lossless codec gets much from them). The packing (message version 3) exploits what the other
two arrays are:

- keypoints: corners are detected at integer pixels; when every keypoint of a message is an
  integer in [0, 65535] it is sent as uint16 (a flag says so; anything else goes as float32;
  ``quantised``: uint16 at 1/8 px, or at whole pixels when every keypoint is at one).
- 3D points: stereo back-projection, x = (u - cx) / fx * z, y = (v - cy) / fy * z. The encoder
  fits x/z and y/z as linear functions of the keypoint (u, v) (4 float64 coefficients in the
  message), sends z, and sends x and y as the *residual* against that prediction (the difference
  of the float32 bit patterns, zigzag-coded: mostly a few units). The decoder makes the same
  prediction from the same bits, so any array - pinhole or not - comes back exactly.
- then every plane is byte-shuffled (byte k of every value together, as Blosc's shuffle filter
  does) and the whole is one Zstandard frame (``zstandard`` from PyPI, level
  :data:`KEYFRAME_ZSTD_LEVEL`).

``lossless`` gives back exactly the same arrays. ``quantised`` first puts keypoints in fixed
point at 1/8 px (uint16, below a corner detector's sub-pixel precision), 3D points at 1 mm
(int16, +-32.767 m; below the stereo depth precision sigma_z = z^2 s / (f b), ~1 cm at 1 m for
EuRoC's 11 cm baseline; x and y as the int16 residual against the prediction in millimetres)
and float descriptors in float16; binary descriptors are left as they are; then as above.

Bytes are little-endian; the message codec (``mrsim.messages``) frames them, versions and CRCs
them. Version-2 packing (before the prediction) is decoded by :mod:`mrsim.compression_v2`.
"""

from __future__ import annotations

import struct

import numpy as np

COMPRESSION_CODES = {"none": 0, "lossless": 1, "quantised": 2}
COMPRESSION_NAMES = {v: k for k, v in COMPRESSION_CODES.items()}
ZSTD_LEVEL = 10  # global messages
KEYFRAME_ZSTD_LEVEL = 15  # keyframe arrays: ~2 % smaller than level 10, ~2.6 ms a keyframe
KEYPOINT_STEP_PX = 1.0 / 8.0
POINT_STEP_M = 1e-3
_U16_MAX = 65535
_I16_MAX = 32767
_HEAD = struct.Struct("<B4d")  # keypoint form, pinhole coefficients ax bx ay by
_KP_FLOAT, _KP_INT, _KP_EIGHTH = 0, 1, 2  # float32; uint16 pixels; uint16 at 1/8 px


_KP_STEP = {_KP_INT: 1.0, _KP_EIGHTH: KEYPOINT_STEP_PX}  # quantised keypoints


class CompressionError(ValueError):
    """Bytes that do not decompress into the arrays the header announces."""


def _zstd():
    import zstandard

    return zstandard


def shuffle(a: np.ndarray) -> bytes:
    """Byte planes of a contiguous array: byte 0 of every value, then byte 1, ..."""
    a = np.ascontiguousarray(a)
    if a.itemsize == 1:
        return a.tobytes()
    return a.view(np.uint8).reshape(-1, a.itemsize).T.tobytes()


def unshuffle(data: bytes, dtype, count: int) -> np.ndarray:
    dt = np.dtype(dtype)
    raw = np.frombuffer(data, np.uint8, count * dt.itemsize)
    if dt.itemsize == 1:
        return raw.view(dt).copy()
    return raw.reshape(dt.itemsize, count).T.copy().view(dt).reshape(count)


def zstd_compress(data: bytes, level: int = ZSTD_LEVEL) -> bytes:
    return _zstd().ZstdCompressor(level=level).compress(data)


def _decompress_at_most(data: bytes, size: int) -> bytes:
    zstandard = _zstd()
    try:
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    except zstandard.ZstdError as exc:
        raise CompressionError(f"zstd: {exc}") from None


def zstd_decompress(data: bytes, size: int) -> bytes:
    """Decompress to exactly ``size`` bytes, or raise :class:`CompressionError`."""
    out = _decompress_at_most(data, size)
    if len(out) != size:
        raise CompressionError(f"zstd: {len(out)} bytes decompressed, expected {size}")
    return out


# -- prediction of x, y from the keypoint and z -----------------------------------------------
def fit_pinhole(uv: np.ndarray, pts: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares x/z = ax u + bx and y/z = ay v + by over the finite points (zeros when
    fewer than two; only the encoder calls it, the coefficients travel in the message)."""
    uv, pts = np.asarray(uv, np.float64), np.asarray(pts, np.float64)
    with np.errstate(all="ignore"):
        ok = np.isfinite(uv).all(1) & np.isfinite(pts).all(1) & (np.abs(pts[:, 2]) > 1e-9)
        out = []
        for axis in (0, 1):
            u, r = uv[ok, axis], pts[ok, axis] / pts[ok, 2]
            if len(u) < 2 or np.ptp(u) == 0:
                out += [0.0, 0.0]
                continue
            a, b = np.linalg.lstsq(np.stack([u, np.ones_like(u)], 1), r, rcond=None)[0]
            out += [float(a), float(b)] if np.isfinite([a, b]).all() else [0.0, 0.0]
    return tuple(out)


def _predict(uv: np.ndarray, z: np.ndarray, coef) -> np.ndarray:
    """(n, 2) float64 prediction of x, y from keypoints and z (same arithmetic both ends)."""
    ax, bx, ay, by = coef
    with np.errstate(all="ignore"):
        return np.stack([(uv[:, 0] * ax + bx) * z, (uv[:, 1] * ay + by) * z], axis=1)


def _zigzag(r: np.ndarray) -> np.ndarray:
    """Signed (wrapped) residuals to unsigned: 0, -1, 1, -2 ... -> 0, 1, 2, 3 ..."""
    bits = r.dtype.itemsize * 8
    u = np.dtype(f"<u{r.dtype.itemsize}")
    return ((r.astype(r.dtype) << 1) ^ (r >> (bits - 1))).view(u)


def _unzigzag(z: np.ndarray, signed) -> np.ndarray:
    one = z.dtype.type(1)
    return ((z >> one) ^ (~(z & one) + one)).view(signed)


def _residual(actual: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Zigzag of actual - predicted in the integer type of their bit pattern (wraps)."""
    u = np.dtype(f"<u{actual.dtype.itemsize}")
    s = np.dtype(f"<i{actual.dtype.itemsize}")
    return _zigzag((actual.view(u) - predicted.view(u)).view(s))


def _unresidual(zz: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    u = np.dtype(f"<u{predicted.dtype.itemsize}")
    s = np.dtype(f"<i{predicted.dtype.itemsize}")
    return (predicted.view(u) + _unzigzag(zz, s).view(u)).view(predicted.dtype)


def _pred_quantised(kq: np.ndarray, step_px: float, zq: np.ndarray, coef) -> np.ndarray:
    """Prediction of x, y in millimetre steps (int16) from quantised keypoints and z."""
    uv = kq.astype(np.float64) * step_px
    p = _predict(uv, zq.astype(np.float64) * POINT_STEP_M, coef) / POINT_STEP_M
    return np.clip(np.nan_to_num(np.rint(p)), -_I16_MAX, _I16_MAX).astype("<i2")


def _pred_lossless(kps: np.ndarray, z: np.ndarray, coef) -> np.ndarray:
    return _predict(kps.astype(np.float64), z.astype(np.float64), coef).astype("<f4")


# -- packing -------------------------------------------------------------------------------------
def planes(kps: np.ndarray, pts: np.ndarray, desc: np.ndarray, method: str):
    """What :func:`pack_arrays` compresses: (keypoint form, pinhole coefficients, {array name:
    its planes}) for the keypoints, 3D points (z, then the x/y residuals) and descriptors."""
    kps = np.ascontiguousarray(kps, "<f4")
    pts = np.ascontiguousarray(pts, "<f4")
    nw = pts.shape[0]
    coef = fit_pinhole(kps[:nw], pts)
    if method == "quantised":
        with np.errstate(invalid="ignore"):  # a NaN quantises to whatever the cast gives
            kq = np.clip(np.rint(kps / KEYPOINT_STEP_PX), 0, _U16_MAX).astype("<u2")
            pq = np.clip(np.rint(pts / POINT_STEP_M), -_I16_MAX, _I16_MAX).astype("<i2")
        form = _KP_EIGHTH
        if not np.any(kq % 8):  # every keypoint at a whole pixel: drop the three zero bits
            form, kq = _KP_INT, kq // 8
        step = _KP_STEP[form]
        res = _residual(np.ascontiguousarray(pq[:, :2]),
                        _pred_quantised(kq[:nw], step, pq[:, 2], coef))
        k, z, d = kq, pq[:, 2].copy(), desc if desc.dtype == np.uint8 else desc.astype("<f2")
    else:
        integer = bool(np.all((kps == np.rint(kps)) & (kps >= 0) & (kps <= _U16_MAX)))
        form = _KP_INT if integer else _KP_FLOAT
        res = _residual(np.ascontiguousarray(pts[:, :2]), _pred_lossless(kps[:nw], pts[:, 2], coef))
        k, z = (kps.astype("<u2") if integer else kps), pts[:, 2].copy()
        d = desc if desc.dtype == np.uint8 else desc.astype("<f4")
    return form, coef, {"keypoints": [k], "points3d": [z, res.T.copy()], "descriptors": [d]}


def pack_arrays(kps: np.ndarray, pts: np.ndarray, desc: np.ndarray, method: str) -> bytes:
    """Compressed bytes (version 3) of a keyframe's keypoints (N, 2), 3D points (n_window, 3)
    and descriptors (N, bytes) uint8 or (N, D) float32, by ``method`` (lossless | quantised)."""
    form, coef, arrays = planes(kps, pts, desc, method)
    raw = _HEAD.pack(form, *coef) + b"".join(shuffle(p) for ps in arrays.values() for p in ps)
    return zstd_compress(raw, KEYFRAME_ZSTD_LEVEL)


def unpack_arrays(data: bytes, n: int, n_window: int, desc_cols: int, binary: bool,
                  method: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`pack_arrays` (quantised values come back at their step)."""
    q = method == "quantised"
    nw = n_window
    # the keypoint form is in the frame itself: decompress at most the larger size, then check
    d_dt = np.dtype(np.uint8 if binary else ("<f2" if q else "<f4"))
    p_dt = np.dtype("<i2" if q else "<f4")
    tail = nw * 3 * p_dt.itemsize + n * desc_cols * d_dt.itemsize
    sizes = {_KP_INT: n * 4, _KP_EIGHTH: n * 4, _KP_FLOAT: n * 8}
    raw = _decompress_at_most(data, _HEAD.size + max(sizes.values()) + tail)
    if len(raw) < _HEAD.size:
        raise CompressionError(f"zstd: {len(raw)} bytes decompressed, too short")
    form, *coef = _HEAD.unpack_from(raw)
    if form not in sizes or form == (_KP_FLOAT if q else _KP_EIGHTH):
        raise CompressionError(f"unknown keypoint form {form}")
    size = _HEAD.size + sizes[form] + tail
    if len(raw) != size:
        raise CompressionError(f"zstd: {len(raw)} bytes decompressed, expected {size}")
    k_dt = np.dtype("<f4" if form == _KP_FLOAT else "<u2")
    u_dt = np.dtype("<u2" if q else "<u4")
    counts = ((n * 2, k_dt), (nw, p_dt), (nw * 2, u_dt), (n * desc_cols, d_dt))
    out, off = [], _HEAD.size
    for c, d in counts:
        out.append(unshuffle(raw[off:off + c * d.itemsize], d, c))
        off += c * d.itemsize
    k, z, res, desc = out
    k = k.reshape(n, 2)
    res = res.reshape(2, nw).T
    if q:
        step = _KP_STEP[form]
        xy = _unresidual(np.ascontiguousarray(res), _pred_quantised(k[:nw], step, z, coef))
        kps = k.astype(np.float32) * np.float32(step)
        pts = np.column_stack([xy, z]).astype(np.float32) * np.float32(POINT_STEP_M)
    else:
        kps = k.astype(np.float32)
        xy = _unresidual(np.ascontiguousarray(res), _pred_lossless(kps[:nw], z, coef))
        pts = np.column_stack([xy, z]).astype(np.float32)
    desc = desc.reshape(n, desc_cols)
    return kps, pts, desc if binary else desc.astype(np.float32)
