"""Undistortion and stereo rectification: exact on projected points, and on real EuRoC frames."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.data.euroc import EurocSequence
from mrsim.data.rectify import stereo_rectification, undistortion
from mrsim.data.types import PinholeCamera
from tests.mrsim.data.test_euroc import CAM0_DISTORTION

CAM0 = PinholeCamera(752, 480, 458.654, 457.296, 367.215, 248.375, distortion=CAM0_DISTORTION)
CAM1 = PinholeCamera(752, 480, 457.587, 456.134, 379.999, 255.238,
                     distortion=(-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05))


def _T_C0_C1() -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.01, -0.02, 0.005]).as_matrix()
    T[:3, 3] = [0.11, 0.001, -0.0005]
    return T


def _project(cam: PinholeCamera, points_cam: np.ndarray) -> np.ndarray:
    import cv2

    uv, _ = cv2.projectPoints(points_cam, np.zeros(3), np.zeros(3), cam.K, np.array(cam.distortion))
    return uv.reshape(-1, 2)


def _rectified(points_px: np.ndarray, cam: PinholeCamera, R: np.ndarray, P: np.ndarray):
    import cv2

    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    return cv2.undistortPoints(points_px.reshape(-1, 1, 2), cam.K, np.array(cam.distortion),
                               R=R, P=P, criteria=criteria).reshape(-1, 2)


def test_projected_points_share_rows_and_give_depth():
    T_C0_C1 = _T_C0_C1()
    rect = stereo_rectification(CAM0, CAM1, T_C0_C1)
    assert rect.baseline_m == pytest.approx(np.linalg.norm(T_C0_C1[:3, 3]), rel=1e-9)
    rng = np.random.default_rng(np.random.SeedSequence(0))
    z_m = rng.uniform(1.0, 20.0, 200)
    x_m, y_m = rng.uniform(-0.4, 0.4, 200) * z_m, rng.uniform(-0.3, 0.3, 200) * z_m
    p0 = np.column_stack([x_m, y_m, z_m])
    T_C1_C0 = np.linalg.inv(T_C0_C1)
    p1 = p0 @ T_C1_C0[:3, :3].T + T_C1_C0[:3, 3]
    r0 = _rectified(_project(CAM0, p0), CAM0, rect.R0, rect.P0)
    r1 = _rectified(_project(CAM1, p1), CAM1, rect.R1, rect.P1)
    np.testing.assert_allclose(r0[:, 1], r1[:, 1], atol=1e-3)  # epipolar lines are rows
    depth_rect_m = (rect.R0 @ p0.T)[2]
    disparity_px = r0[:, 0] - r1[:, 0]
    np.testing.assert_allclose(disparity_px, rect.K_rect[0, 0] * rect.baseline_m / depth_rect_m,
                               rtol=1e-4)
    # without rectification the rows differ: the check above can fail
    assert np.abs(_project(CAM0, p0)[:, 1] - _project(CAM1, p1)[:, 1]).max() > 5.0


def test_maps_agree_with_point_rectification():
    rect = stereo_rectification(CAM0, CAM1, _T_C0_C1())
    map_x, map_y = rect.maps0
    assert map_x.shape == (480, 752) and map_x.dtype == np.float32
    # the map at a rectified pixel points at the raw pixel that rectifies back onto it
    for u, v in ((100, 80), (376, 240), (600, 400)):
        raw = np.array([[map_x[v, u], map_y[v, u]]], dtype=np.float64)
        np.testing.assert_allclose(_rectified(raw, CAM0, rect.R0, rect.P0)[0], [u, v], atol=0.01)


def test_undistortion_straightens_and_keeps_centre():
    und = undistortion(CAM0)
    assert und.size_px == (752, 480)
    img = np.zeros((480, 752), np.uint8)
    img[200:280, 300:450] = 255
    out = und.apply(img)
    assert out.shape == img.shape and out.dtype == np.uint8
    # an undistorted camera's maps are the identity
    plain = undistortion(PinholeCamera(752, 480, 458.0, 457.0, 367.0, 248.0))
    yy, xx = np.mgrid[0:480, 0:752]
    np.testing.assert_allclose(plain.map_x, xx, atol=1e-3)
    np.testing.assert_allclose(plain.map_y, yy, atol=1e-3)
    with pytest.raises(ValueError, match="cam must be 0 or 1"):
        stereo_rectification(CAM0, CAM1, _T_C0_C1()).rectify(img, 2)


def _orb_dy(img0: np.ndarray, img1: np.ndarray) -> np.ndarray:
    import cv2

    orb = cv2.ORB_create(1000)
    k0, d0 = orb.detectAndCompute(img0, None)
    k1, d1 = orb.detectAndCompute(img1, None)
    pairs = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(d0, d1, k=2)
    good = [m for m, n in pairs if m.distance < 0.7 * n.distance]
    return np.array([k0[m.queryIdx].pt[1] - k1[m.trainIdx].pt[1] for m in good])


def test_real_micro_pair_rectifies_to_rows(shared_data):
    seq = EurocSequence(shared_data / "euroc_v101_micro")
    rect = stereo_rectification(seq.cam0, seq.cam1, seq.T_C0_C1)
    assert rect.baseline_m == pytest.approx(0.110, abs=0.002)
    for i in (0, 60):
        dy_raw = _orb_dy(seq.image(i, 0), seq.image(i, 1))
        dy = _orb_dy(rect.rectify(seq.image(i, 0), 0), rect.rectify(seq.image(i, 1), 1))
        assert len(dy) > 100
        assert np.median(np.abs(dy)) < 0.5 and np.mean(np.abs(dy) < 1.5) > 0.5
        assert np.median(np.abs(dy_raw)) > 5.0 and np.mean(np.abs(dy_raw) < 1.5) < 0.1
