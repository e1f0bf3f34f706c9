"""Distances between descriptor rows for the vocabulary: Hamming on uint64-packed binary rows
(XOR + popcount 8 bytes at once), squared L2 on float rows, in bounded blocks while training."""

from __future__ import annotations

import numpy as np

CHUNK_ROWS = 32768  # rows per distance block while training (bounds temporary memory)


def to_u64(desc_u8: np.ndarray) -> np.ndarray:
    """(N, B) packed uint8 -> (N, ceil(B / 8)) uint64, zero padded: XOR + popcount 8 bytes at once."""
    desc_u8 = np.ascontiguousarray(desc_u8, dtype=np.uint8)
    pad = (-desc_u8.shape[1]) % 8
    if pad:
        desc_u8 = np.pad(desc_u8, ((0, 0), (0, pad)))
    return desc_u8.view(np.uint64)


if hasattr(np, "bitwise_count"):  # numpy >= 2.0

    def popcount(x: np.ndarray) -> np.ndarray:
        return np.bitwise_count(x)

else:  # pragma: no cover - numpy 1.x
    POPCOUNT8 = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(1).astype(np.uint8)

    def popcount(x: np.ndarray) -> np.ndarray:
        return POPCOUNT8[x.view(np.uint8)].reshape(x.shape + (x.itemsize,)).sum(-1)


def hamming(a64: np.ndarray, b64: np.ndarray) -> np.ndarray:
    """Hamming distances (N, K) between uint64-packed rows ``a64`` (N, W) and ``b64`` (K, W)."""
    return popcount(a64[:, None, :] ^ b64[None, :, :]).sum(axis=-1, dtype=np.int64)


def sq_l2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared L2 distances (N, K) between float rows ``a`` (N, D) and ``b`` (K, D)."""
    d = (a * a).sum(1)[:, None] - 2.0 * (a @ b.T) + (b * b).sum(1)[None, :]
    return np.maximum(d, 0.0)


def distances(x: np.ndarray, centres: np.ndarray, binary: bool) -> np.ndarray:
    """Distances (N, K), in blocks of rows; squared for L2 (k-means++ weights use them as D^2)."""
    fn = hamming if binary else sq_l2
    if len(x) <= CHUNK_ROWS:
        return fn(x, centres)
    return np.concatenate([fn(x[i : i + CHUNK_ROWS], centres) for i in range(0, len(x), CHUNK_ROWS)])

