"""Compression of a keyframe's arrays (``exchange.compression``); pure functions on bytes.

- ``lossless``: the float32 arrays (keypoints, 3D points, float descriptors) are byte-shuffled
  (byte k of every value together, as Blosc's shuffle filter does: sign/exponent bytes repeat,
  mantissa bytes do not) and everything is compressed with Zstandard (``zstandard`` from PyPI,
  level :data:`ZSTD_LEVEL`). Decoding gives back exactly the same arrays.
- ``quantised``: keypoints in fixed point at 1/8 px (uint16, below the sub-pixel precision of
  a corner detector), 3D points at 1 mm (int16, +-32.767 m; below the stereo depth precision
  sigma_z = z^2 s / (f b), ~1 cm at 1 m for EuRoC's 11 cm baseline), float descriptors in
  float16; binary descriptors are left as they are (already one bit per bit); then ``lossless``.

Bytes are little-endian; the message codec (``mrsim.messages``) frames them, versions and CRCs
them.
"""

from __future__ import annotations

import numpy as np

COMPRESSION_CODES = {"none": 0, "lossless": 1, "quantised": 2}
COMPRESSION_NAMES = {v: k for k, v in COMPRESSION_CODES.items()}
ZSTD_LEVEL = 10
KEYPOINT_STEP_PX = 1.0 / 8.0
POINT_STEP_M = 1e-3
_U16_MAX = 65535
_I16_MAX = 32767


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


def zstd_compress(data: bytes) -> bytes:
    return _zstd().ZstdCompressor(level=ZSTD_LEVEL).compress(data)


def zstd_decompress(data: bytes, size: int) -> bytes:
    """Decompress to exactly ``size`` bytes, or raise :class:`CompressionError`."""
    zstandard = _zstd()
    try:
        out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    except zstandard.ZstdError as exc:
        raise CompressionError(f"zstd: {exc}") from None
    if len(out) != size:
        raise CompressionError(f"zstd: {len(out)} bytes decompressed, expected {size}")
    return out


def _planes(kps: np.ndarray, pts: np.ndarray, desc: np.ndarray, quantised: bool) -> list:
    if quantised:
        kq = np.clip(np.rint(kps / KEYPOINT_STEP_PX), 0, _U16_MAX).astype("<u2")
        pq = np.clip(np.rint(pts / POINT_STEP_M), -_I16_MAX, _I16_MAX).astype("<i2")
        dq = desc if desc.dtype == np.uint8 else desc.astype("<f2")
        return [kq, pq, dq]
    return [kps.astype("<f4"), pts.astype("<f4"),
            desc if desc.dtype == np.uint8 else desc.astype("<f4")]


def pack_arrays(kps: np.ndarray, pts: np.ndarray, desc: np.ndarray, method: str) -> bytes:
    """Compressed bytes of a keyframe's keypoints (N, 2), 3D points (n_window, 3) and
    descriptors (N, bytes) uint8 or (N, D) float32, by ``method`` (lossless | quantised)."""
    planes = _planes(kps, pts, desc, method == "quantised")
    return zstd_compress(b"".join(shuffle(p) for p in planes))


def unpack_arrays(data: bytes, n: int, n_window: int, desc_cols: int, binary: bool,
                  method: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`pack_arrays` (quantised values come back at their step)."""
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
