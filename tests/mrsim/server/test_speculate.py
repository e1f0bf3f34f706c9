"""Verification run ahead in threads gives the sequential results and generator state."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from mrsim.server.speculate import Speculation
from mrsim.server.verify import KeyframeObs, match_candidate, solve_pnp, verify_loop
from tests.mrsim.server.test_verify import K, _pose, _scene


def _candidates(rng):
    """One query's loop candidates: a true view, the same features with their 3D points shuffled
    (matches, wrong geometry), too few 3D points, the true view with noisier points, and one
    without features (None)."""
    query, near, _ = _scene(rng, _pose([0.02, -0.2, 0.05], [0.4, 0.0, 0.2]))
    pts = near.points3d_cam
    shuffled = KeyframeObs(near.keypoints_xy, near.descriptors, pts[rng.permutation(len(pts))])
    few = KeyframeObs(near.keypoints_xy, near.descriptors, pts[:20])
    noisy = KeyframeObs(near.keypoints_xy, near.descriptors,
                        (pts + rng.normal(0, 0.02, pts.shape)).astype(np.float32))
    return query, [near, shuffled, few, noisy, None]


@pytest.mark.parametrize(("skip", "threads"), [((), 0), ((), 2), ((0,), 2), ((1, 3), 2),
                                              ((0, 1, 2, 3), 2)])
def test_results_and_draws_equal_the_sequential_ones(skip, threads):
    query, cands = _candidates(np.random.default_rng(4))

    def match(c):
        return match_candidate(query, c, binary=True)

    def solve(c, m, order):
        return solve_pnp(m, order, K)

    seq_rng, par_rng = np.random.default_rng(11), np.random.default_rng(11)
    pool = ThreadPoolExecutor(threads) if threads else None
    spec = Speculation(cands, match, solve, par_rng, 25, pool)
    for i, c in enumerate(cands):
        if c is None or i in skip:  # the caller skips a candidate: no draw, in both
            continue
        want = verify_loop(query, c, K, binary=True, rng=seq_rng)
        got = spec.result(i, par_rng)
        assert (got.accepted, got.inliers, got.matches, got.reason) == (
            want.accepted, want.inliers, want.matches, want.reason)
        if want.T_cand_query is None:
            assert got.T_cand_query is None
        else:
            assert np.array_equal(got.T_cand_query, want.T_cand_query)
    assert seq_rng.bit_generator.state == par_rng.bit_generator.state
    if threads and not skip:
        assert (spec.hits, spec.misses) == (4, 0)  # every guess used
    if threads and skip == (0,):  # the guesses after it drew from the skipped one's state
        assert (spec.hits, spec.misses) == (1, 2)  # (too few matches: no draw, a hit)


def test_only_opencv_estimators_are_run_ahead(monkeypatch):
    """PoseLib's verifications cost less than a thread hand-off: they run in sequence; OpenCV's
    run ahead on up to two of the cores this process may use."""
    from mrsim.server import speculate

    assert speculate.default_workers("poselib") == 1
    monkeypatch.setattr(speculate.os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    assert speculate.default_workers("ransac") == speculate.default_workers("usac-fast") == 2
    monkeypatch.setattr(speculate.os, "sched_getaffinity", lambda pid: {0})
    assert speculate.default_workers("ransac") == 1
