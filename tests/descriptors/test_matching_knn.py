"""descriptors.matching's nearest-two search equals OpenCV's knnMatch, ties included."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from descriptors.matching import _nearest_two, distances


def _knn(a, b, binary, k):
    knn = cv2.BFMatcher(cv2.NORM_HAMMING if binary else cv2.NORM_L2).knnMatch(a, b, k=k)
    return (np.array([[m.trainIdx for m in r] for r in knn]),
            np.array([[m.distance for m in r] for r in knn]))


@pytest.mark.parametrize("binary", [True, False])
def test_nearest_two_is_knnmatch_with_ties(binary):
    rng = np.random.default_rng(3)
    for _ in range(40):
        na, nb = (int(n) for n in rng.integers(1, 120, 2))
        if binary:  # rows drawn from a few prototypes: many exact ties
            protos = rng.integers(0, 256, (12, 32), dtype=np.uint8)
        else:
            protos = np.round(rng.normal(size=(12, 16)), 1).astype(np.float32)
        a, b = protos[rng.integers(0, 12, na)], protos[rng.integers(0, 12, nb)]
        k = min(2, nb)
        idx, best, second = _nearest_two(a, b, binary)
        ref_idx, ref_dist = _knn(a, b, binary, k)
        assert np.array_equal(idx, ref_idx[:, 0])
        assert np.array_equal(best, ref_dist[:, 0])
        assert np.array_equal(second, ref_dist[:, 1] if k > 1 else np.full(na, np.inf))
        d = distances(a, b, binary=binary)
        assert np.allclose(best, d.min(axis=1), atol=1e-4)


def _reference_match(a, b, binary, ratio, mutual):
    """match() from the whole distance matrix: argmin (lowest index on ties) both ways."""
    d = distances(a, b, binary=binary).astype(np.float64)
    idx_b = d.argmin(axis=1)
    best = d[np.arange(len(a)), idx_b]
    keep = np.ones(len(a), dtype=bool)
    if ratio is not None:
        second = np.sort(d, axis=1)[:, 1] if d.shape[1] > 1 else np.full(len(a), np.inf)
        keep &= best < ratio * second if d.shape[1] > 1 else False
    if mutual:
        keep &= d.argmin(axis=0)[idx_b] == np.arange(len(a))
    return np.flatnonzero(keep), idx_b[keep]


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("ratio,mutual", [(None, True), (0.8, True), (0.8, False), (1.0, True)])
def test_match_is_the_brute_force_answer_ties_included(binary, ratio, mutual):
    from descriptors.matching import match

    rng = np.random.default_rng(5)
    for _ in range(30):
        na, nb = (int(n) for n in rng.integers(1, 90, 2))
        if binary:
            protos = rng.integers(0, 256, (10, 8), dtype=np.uint8)
        else:  # small integers: squared distances exact, so ties are ties in either computation
            protos = np.round(3 * rng.normal(size=(10, 16))).astype(np.float32)
        a, b = protos[rng.integers(0, 10, na)], protos[rng.integers(0, 10, nb)]
        # a few distinct rows too, so that some pass the ratio test
        a = np.concatenate([a, b[: nb // 3]])
        ia, ib, _ = match(a, b, binary=binary, ratio=ratio, mutual=mutual)
        ref_a, ref_b = _reference_match(a, b, binary, ratio, mutual)
        assert np.array_equal(ia, ref_a) and np.array_equal(ib, ref_b)
