"""Pure descriptor distances and nearest-neighbour matching (numpy only).

Binary descriptors are packed ``uint8`` rows compared by Hamming distance; float descriptors are
``float32`` rows compared by Euclidean (L2) distance.
"""

from __future__ import annotations

import numpy as np

from descriptors.errors import DescriptorError


def _as_2d(name: str, a: np.ndarray, dtype) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 2:
        raise DescriptorError(f"{name} must be a 2-D array of descriptor rows, got shape {a.shape}")
    return a.astype(dtype, copy=False)


def hamming_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """All Hamming distances between packed binary rows.

    Shape:
        a: (Na, B) uint8, b: (Nb, B) uint8 -> (Na, Nb) int32 bit counts.
    """
    a = _as_2d("a", a, np.uint8)
    b = _as_2d("b", b, np.uint8)
    if a.shape[1] != b.shape[1]:
        raise DescriptorError(f"descriptor widths differ: {a.shape[1]} vs {b.shape[1]} bytes")
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.zeros((a.shape[0], b.shape[0]), dtype=np.int32)
    out = np.empty((a.shape[0], b.shape[0]), dtype=np.int32)
    step = max(1, (1 << 20) // max(1, b.shape[0] * a.shape[1]))  # bounded temporaries
    for i in range(0, a.shape[0], step):
        out[i:i + step] = np.bitwise_count(a[i:i + step, None, :] ^ b[None, :, :]).sum(
            axis=2, dtype=np.int32)
    return out


def l2_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """All Euclidean distances between float rows.

    Shape:
        a: (Na, D), b: (Nb, D) -> (Na, Nb) float32.
    """
    a = _as_2d("a", a, np.float64)
    b = _as_2d("b", b, np.float64)
    if a.shape[1] != b.shape[1]:
        raise DescriptorError(f"descriptor dimensions differ: {a.shape[1]} vs {b.shape[1]}")
    sq = (a * a).sum(axis=1)[:, None] + (b * b).sum(axis=1)[None, :] - 2.0 * (a @ b.T)
    return np.sqrt(np.maximum(sq, 0.0)).astype(np.float32)


def distances(a: np.ndarray, b: np.ndarray, *, binary: bool) -> np.ndarray:
    """Hamming distances for binary descriptors, else L2 distances, as (Na, Nb) float32."""
    return (hamming_distances(a, b) if binary else l2_distances(a, b)).astype(np.float32)


def match(
    desc_a: np.ndarray,
    desc_b: np.ndarray,
    *,
    binary: bool,
    ratio: float | None = None,
    mutual: bool = True,
    max_distance: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Match every row of ``desc_a`` to its nearest row of ``desc_b``, then filter.

    Filters, each optional: Lowe's ratio test (best < ``ratio`` * second best), the mutual
    nearest-neighbour check, and an absolute ``max_distance``. Ties go to the lower index, so
    the result is deterministic.

    Returns:
        idx_a (M,) int64, idx_b (M,) int64, dist (M,) float32, ordered by ``idx_a``.
    """
    if ratio is not None and not 0.0 < ratio <= 1.0:
        raise DescriptorError(f"ratio must be in (0, 1] or None, got {ratio}")
    if max_distance is not None and max_distance < 0:
        raise DescriptorError(f"max_distance must be >= 0 or None, got {max_distance}")
    a = _as_2d("desc_a", desc_a, np.uint8 if binary else np.float32)
    b = _as_2d("desc_b", desc_b, np.uint8 if binary else np.float32)
    if a.shape[1] != b.shape[1]:
        raise DescriptorError(f"descriptor widths differ: {a.shape[1]} vs {b.shape[1]}")
    n_a, n_b = a.shape[0], b.shape[0]
    empty = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0, np.float32))
    if n_a == 0 or n_b == 0:
        return empty
    idx_b, best, second = _nearest_two(a, b, binary)
    idx_a = np.arange(n_a, dtype=np.int64)
    keep = np.ones(n_a, dtype=bool)
    if ratio is not None:
        keep &= (best < ratio * second) if n_b >= 2 else False
    if mutual and keep.any():  # only the rows still kept need their match's nearest row back
        cols = np.unique(idx_b[keep])
        back = np.full(n_b, -1, dtype=np.int64)
        back[cols] = _nearest_two(b[cols], a, binary, k=1)[0]
        keep &= back[idx_b] == idx_a
    if max_distance is not None:
        keep &= best <= max_distance
    return idx_a[keep], idx_b[keep], best[keep].astype(np.float32)


def _nearest_two(a: np.ndarray, b: np.ndarray, binary: bool, k: int = 2):
    """Nearest (and second nearest) row of ``b`` for every row of ``a``: OpenCV's brute-force
    kernel (SIMD popcount / L2), the same result as ``argmin`` over :func:`distances`.

    ``cv2.batchDistance(..., K=k)`` is what ``cv2.BFMatcher.knnMatch`` runs for one train set
    (same neighbours, same tie order, same distances), returned as arrays instead of a list of
    ``DMatch`` objects that would cost more to convert than to compute.
    """
    import cv2

    k = min(k, len(b))
    norm, dtype = (cv2.NORM_HAMMING, cv2.CV_32S) if binary else (cv2.NORM_L2, cv2.CV_32F)
    dist, nidx = cv2.batchDistance(a, b, dtype, normType=norm, K=k, update=0, crosscheck=False)
    idx = nidx[:, 0].astype(np.int64)
    best = dist[:, 0].astype(np.float64)
    second = dist[:, 1].astype(np.float64) if k > 1 else np.full(len(a), np.inf)
    return idx, best, second
