"""Geometric loop verification on synthetic geometry: random 3D points seen by two cameras."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mrsim.geometry import inv_T, rotation_angle
from mrsim.server.verify import (
    PNP_METHODS,
    KeyframeObs,
    LoopCandidateResult,
    camera_to_body,
    verify_loop,
)

K = np.array([[458.654, 0.0, 367.215], [0.0, 457.296, 248.375], [0.0, 0.0, 1.0]])
WIDTH, HEIGHT = 752, 480


def _pose(rotvec, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = t
    return T


def _project(points_cam: np.ndarray) -> np.ndarray:
    uvw = points_cam @ K.T
    return uvw[:, :2] / uvw[:, 2:3]


def _flip_bits(desc: np.ndarray, p: float, rng) -> np.ndarray:
    bits = np.unpackbits(desc, axis=1)
    return np.packbits(bits ^ (rng.random(bits.shape) < p), axis=1)


def _scene(
    rng,
    T_cand_query,
    *,
    n_shared=150,
    n_extra=400,
    wrong_fraction=0.25,
    noise_px=0.5,
    binary=True,
):
    """Candidate with 3D window features; a query that sees the same points from another pose.

    ``wrong_fraction`` of the shared query features get the descriptor of another point
    (confident but geometrically wrong matches: RANSAC must throw them out).
    """
    # points in front of the candidate camera, inside its image, 2..8 m away
    uv = rng.uniform([40, 40], [WIDTH - 40, HEIGHT - 40], size=(n_shared, 2))
    z = rng.uniform(2.0, 8.0, size=n_shared)
    pts_cand = np.column_stack([(uv[:, 0] - K[0, 2]) / K[0, 0] * z, (uv[:, 1] - K[1, 2]) / K[1, 1] * z, z])
    pts_query = pts_cand @ inv_T(T_cand_query)[:3, :3].T + inv_T(T_cand_query)[:3, 3]
    assert np.all(pts_query[:, 2] > 0.5)
    kp_query_shared = _project(pts_query) + rng.normal(0, noise_px, size=(n_shared, 2))

    if binary:
        desc_shared = rng.integers(0, 256, size=(n_shared, 32), dtype=np.uint8)
        desc_query_shared = _flip_bits(desc_shared, 0.04, rng)
        extra = lambda n: rng.integers(0, 256, size=(n, 32), dtype=np.uint8)
    else:
        desc_shared = rng.normal(size=(n_shared, 128)).astype(np.float32)
        desc_query_shared = (desc_shared + rng.normal(0, 0.1, size=desc_shared.shape)).astype(np.float32)
        extra = lambda n: rng.normal(size=(n, 128)).astype(np.float32)
    n_wrong = int(wrong_fraction * n_shared)
    wrong = rng.choice(n_shared, size=n_wrong, replace=False)
    kp_query_shared[wrong] = rng.uniform([0, 0], [WIDTH, HEIGHT], size=(n_wrong, 2))

    candidate = KeyframeObs(
        keypoints_xy=np.vstack([uv, rng.uniform([0, 0], [WIDTH, HEIGHT], size=(n_extra, 2))]).astype(np.float32),
        descriptors=np.vstack([desc_shared, extra(n_extra)]),
        points3d_cam=pts_cand.astype(np.float32),
    )
    query_order = rng.permutation(n_shared + n_extra)  # the query's shared features anywhere
    query = KeyframeObs(
        keypoints_xy=np.vstack(
            [kp_query_shared, rng.uniform([0, 0], [WIDTH, HEIGHT], size=(n_extra, 2))]
        )[query_order].astype(np.float32),
        descriptors=np.vstack([desc_query_shared, extra(n_extra)])[query_order],
        points3d_cam=np.zeros((0, 3), np.float32),
    )
    return query, candidate, n_shared - n_wrong


def _assert_pose_close(T_est, T_true, trans_m, rot_rad):
    delta = inv_T(T_true) @ T_est
    assert np.linalg.norm(delta[:3, 3]) < trans_m
    assert rotation_angle(delta[:3, :3]) < rot_rad


@pytest.mark.parametrize("binary", [True, False])
def test_recovers_relative_pose_with_outliers_and_noise(binary):
    rng = np.random.default_rng(1)
    T_true = _pose([0.05, -0.3, 0.1], [0.6, -0.1, 0.4])
    query, cand, n_good = _scene(rng, T_true, binary=binary)
    res = verify_loop(query, cand, K, binary=binary, rng=np.random.default_rng(5))
    assert isinstance(res, LoopCandidateResult)
    assert res.accepted, res.reason
    assert res.reason == ""
    # every correct correspondence is an inlier, almost no wrong one is
    assert n_good * 0.9 <= res.inliers <= n_good + 5
    assert res.matches >= res.inliers
    assert res.rmse_px < 1.5
    _assert_pose_close(res.T_cand_query, T_true, trans_m=0.05, rot_rad=np.deg2rad(0.5))


def test_deterministic_under_seed():
    rng = np.random.default_rng(2)
    query, cand, _ = _scene(rng, _pose([0, 0.2, 0], [0.3, 0, 0.2]), wrong_fraction=0.5)
    a = verify_loop(query, cand, K, binary=True, rng=np.random.default_rng(9))
    b = verify_loop(query, cand, K, binary=True, rng=np.random.default_rng(9))
    assert a.accepted and b.accepted
    assert a.inliers == b.inliers
    np.testing.assert_array_equal(a.T_cand_query, b.T_cand_query)


def test_unrelated_candidate_is_rejected():
    rng = np.random.default_rng(3)
    query, _, _ = _scene(rng, _pose([0, 0.1, 0], [0.2, 0, 0]))
    _, other, _ = _scene(rng, _pose([0, 0.1, 0], [0.2, 0, 0]))  # fresh random descriptors
    res = verify_loop(query, other, K, binary=True, rng=np.random.default_rng(0))
    assert not res.accepted
    assert "matches" in res.reason or "inliers" in res.reason
    assert res.inliers < 25


def test_same_descriptors_wrong_geometry_is_rejected():
    """Matches that agree in appearance but not in geometry (perceptual aliasing) fail PnP."""
    rng = np.random.default_rng(4)
    query, cand, _ = _scene(rng, _pose([0, 0.1, 0], [0.2, 0, 0]), wrong_fraction=0.0)
    shuffled = KeyframeObs(
        keypoints_xy=rng.permutation(query.keypoints_xy),
        descriptors=query.descriptors,
        points3d_cam=query.points3d_cam,
    )
    res = verify_loop(shuffled, cand, K, binary=True, rng=np.random.default_rng(0))
    assert not res.accepted
    assert res.matches >= 100  # plenty of descriptor matches, yet no consistent pose
    assert "inliers" in res.reason


def test_min_inliers_threshold_decides():
    rng = np.random.default_rng(5)
    query, cand, _ = _scene(rng, _pose([0, 0.1, 0], [0.2, 0, 0.1]), n_shared=60, wrong_fraction=0.0)
    ok = verify_loop(query, cand, K, binary=True, rng=np.random.default_rng(0), min_inliers=40)
    strict = verify_loop(query, cand, K, binary=True, rng=np.random.default_rng(0), min_inliers=80)
    assert ok.accepted
    assert not strict.accepted and "80" in strict.reason


def test_points_without_depth_and_explicit_index_are_used_correctly():
    rng = np.random.default_rng(6)
    T_true = _pose([0.02, 0.15, -0.03], [0.4, 0.05, 0.1])
    query, cand, _ = _scene(rng, T_true, wrong_fraction=0.0)
    n3d = len(cand.points3d_cam)
    # move the 3D features to the end of the feature list, and give some no depth
    order = np.r_[n3d : len(cand.keypoints_xy), 0:n3d]
    points = cand.points3d_cam.copy()
    points[:10] = np.nan
    moved = KeyframeObs(
        keypoints_xy=cand.keypoints_xy[order],
        descriptors=cand.descriptors[order],
        points3d_cam=points,
        point_index=np.arange(len(order) - n3d, len(order)),
    )
    res = verify_loop(query, moved, K, binary=True, rng=np.random.default_rng(0))
    assert res.accepted
    _assert_pose_close(res.T_cand_query, T_true, trans_m=0.05, rot_rad=np.deg2rad(0.5))


def test_empty_inputs_are_rejected_not_crashing():
    empty = KeyframeObs(np.zeros((0, 2), np.float32), np.zeros((0, 32), np.uint8), np.zeros((0, 3)))
    res = verify_loop(empty, empty, K, binary=True, rng=np.random.default_rng(0))
    assert not res.accepted and res.matches == 0 and res.T_cand_query is None


def test_keyframe_obs_validates_shapes():
    with pytest.raises(ValueError, match="descriptors"):
        KeyframeObs(np.zeros((3, 2)), np.zeros((2, 32), np.uint8), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="point_index"):
        KeyframeObs(np.zeros((3, 2)), np.zeros((3, 32), np.uint8), np.zeros((2, 3)), np.array([0, 5]))


def test_camera_to_body_conjugates():
    T_B_C = _pose([0.0, 0.0, np.pi / 2], [0.1, 0.0, 0.0])
    T_ca_cb = _pose([0.1, 0.0, 0.0], [1.0, 0.0, 0.0])
    T_ba_bb = camera_to_body(T_ca_cb, T_B_C)
    # consistent with T_world_body = T_world_cam inv(T_B_C)
    T_w_ca = _pose([0.2, 0.1, 0.3], [1, 2, 3])
    T_w_cb = T_w_ca @ T_ca_cb
    expected = inv_T(T_w_ca @ inv_T(T_B_C)) @ (T_w_cb @ inv_T(T_B_C))
    np.testing.assert_allclose(T_ba_bb, expected, atol=1e-12)


@pytest.mark.parametrize("method", PNP_METHODS)
def test_every_pnp_method_recovers_the_pose_and_rejects_aliasing(method):
    rng = np.random.default_rng(11)
    T_true = _pose([0.05, -0.3, 0.1], [0.6, -0.1, 0.4])
    query, cand, n_good = _scene(rng, T_true, wrong_fraction=0.5)
    res = verify_loop(query, cand, K, binary=True, rng=np.random.default_rng(5), method=method)
    assert res.accepted, res.reason
    assert n_good * 0.9 <= res.inliers <= n_good + 5
    _assert_pose_close(res.T_cand_query, T_true, trans_m=0.05, rot_rad=np.deg2rad(0.5))
    shuffled = KeyframeObs(rng.permutation(query.keypoints_xy), query.descriptors, query.points3d_cam)
    bad = verify_loop(shuffled, cand, K, binary=True, rng=np.random.default_rng(0), method=method)
    assert not bad.accepted and "inliers" in bad.reason


@pytest.mark.parametrize("method", ["usac-fast", "poselib"])
def test_estimator_gives_the_same_answer_in_any_thread(method):
    """Runs verify in a thread pool: the estimator must not depend on the thread or the call."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(12)
    query, cand, _ = _scene(rng, _pose([0, 0.2, 0], [0.3, 0, 0.2]), wrong_fraction=0.6)

    def once(_):
        r = verify_loop(query, cand, K, binary=True, rng=np.random.default_rng(9), method=method)
        return r.inliers, r.T_cand_query.tobytes()

    first = once(0)
    with ThreadPoolExecutor(2) as pool:
        assert set(pool.map(once, range(12))) == {first}


def test_unknown_pnp_method_is_an_error():
    rng = np.random.default_rng(13)
    query, cand, _ = _scene(rng, _pose([0, 0.1, 0], [0.2, 0, 0]))
    with pytest.raises(ValueError, match="usac-fast"):
        verify_loop(query, cand, K, binary=True, rng=np.random.default_rng(0), method="lmeds")


def test_poselib_camera_follows_opencv_distortion():
    """The OpenCV camera becomes PoseLib's: pinhole without distortion, OPENCV with k1 k2 p1 p2,
    FULL_OPENCV with k3..k6; skew and other sizes are refused in one line."""
    from mrsim.server.verify import poselib_camera

    assert poselib_camera(K, np.zeros(5))["model"] == "PINHOLE"
    cam = poselib_camera(K, np.array([-0.28, 0.07, 2e-4, 2e-5]))
    assert cam["model"] == "OPENCV" and cam["params"][4:] == [-0.28, 0.07, 2e-4, 2e-5]
    full = poselib_camera(K, np.array([-0.28, 0.07, 2e-4, 2e-5, 0.01]))
    assert full["model"] == "FULL_OPENCV" and len(full["params"]) == 12 and full["params"][8] == 0.01
    skewed = K.copy()
    skewed[0, 1] = 0.5
    with pytest.raises(ValueError, match="skew"):
        poselib_camera(skewed, np.zeros(5))
    with pytest.raises(ValueError, match="4, 5 or 8"):
        poselib_camera(K, np.zeros(14))


def test_poselib_undistorts_like_opencv():
    """A distorted camera: PoseLib and OpenCV's RANSAC find the same pose from the same matches."""
    import cv2

    rng = np.random.default_rng(21)
    dist = np.array([-0.28, 0.07, 2e-4, 2e-5, 0.0])
    T = _pose([0.02, 0.1, -0.05], [0.3, -0.1, 0.2])
    pts = rng.uniform([-2, -1.5, 3], [2, 1.5, 8], (200, 3))
    R, t = T[:3, :3], T[:3, 3]
    proj, _ = cv2.projectPoints(pts @ R.T + t, np.zeros(3), np.zeros(3), K, dist)
    from mrsim.server.verify import _opencv_pnp, _poselib_pnp

    obj = np.ascontiguousarray(pts)
    img = np.ascontiguousarray(proj.reshape(-1, 2))
    for found in (_poselib_pnp(obj, img, K, dist, 2.0, 300, 20),
                  _opencv_pnp(obj, img, K, dist, 2.0, 300, 20, "ransac")):
        rvec, tvec = found
        np.testing.assert_allclose(cv2.Rodrigues(rvec)[0], R, atol=1e-6)
        np.testing.assert_allclose(tvec.reshape(3), t, atol=1e-6)
