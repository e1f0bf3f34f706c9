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
