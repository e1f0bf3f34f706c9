"""k-means at one node of the vocabulary tree: k-means++ seeding (Arthur & Vassilvitskii), Lloyd
iterations with k-majority centres for binary rows and mean centres for float rows."""

from __future__ import annotations

import numpy as np

from mrsim.server.bow.distances import distances, to_u64


def _kmeanspp(x: np.ndarray, k: int, binary: bool, rng: np.random.Generator) -> np.ndarray:
    """Indices of up to ``k`` distinct seeds chosen with D^2 weighting (Arthur & Vassilvitskii)."""
    seeds = [int(rng.integers(len(x)))]
    nearest = distances(x, x[seeds], binary)[:, 0].astype(np.float64)
    for _ in range(1, k):
        weight = nearest**2 if binary else nearest  # L2 distances are already squared
        total = weight.sum()
        if total <= 0.0:  # every remaining point coincides with a seed
            break
        idx = int(rng.choice(len(x), p=weight / total))
        seeds.append(idx)
        nearest = np.minimum(nearest, distances(x, x[idx : idx + 1], binary)[:, 0])
    return np.asarray(seeds)


def _centre_of(members: np.ndarray, bits: np.ndarray | None, binary: bool) -> np.ndarray:
    if binary:  # k-majority: a bit is set when more than half of the members set it
        ones = bits.sum(axis=0, dtype=np.int64)
        return np.packbits(2 * ones > len(bits))
    return members.mean(axis=0, dtype=np.float64).astype(np.float32)


def kmeans(
    x: np.ndarray, x64: np.ndarray | None, k: int, binary: bool, rng: np.random.Generator, max_iter: int
) -> tuple[np.ndarray, np.ndarray]:
    """Cluster ``x``; returns (centres (C, B), labels (N,)) with ``C <= k`` non-empty clusters.

    The labels are the nearest centre of each row for the returned centres, so that descending
    the tree later reproduces the training partition exactly.
    """
    work = x64 if binary else x
    bits = np.unpackbits(x, axis=1) if binary else None
    centres = x[_kmeanspp(work, k, binary, rng)]
    labels = None
    for _ in range(max_iter):
        cw = to_u64(centres) if binary else centres
        new = np.argmin(distances(work, cw, binary), axis=1)
        if labels is not None and np.array_equal(new, labels):
            break
        labels = new
        keep = [c for c in range(len(centres)) if np.any(labels == c)]
        centres = np.stack(
            [
                _centre_of(x[labels == c], bits[labels == c] if binary else None, binary)
                for c in keep
            ]
        )
    cw = to_u64(centres) if binary else centres
    labels = np.argmin(distances(work, cw, binary), axis=1)
    used = np.unique(labels)
    remap = np.full(len(centres), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return centres[used], remap[labels]


def distinct_rows(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique rows in first-seen order, and each row's index into them."""
    _, first, inverse = np.unique(x, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return x[first[order]], rank[inverse.reshape(-1)]

