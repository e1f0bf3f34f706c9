"""The EuRoC loader on real data (../shared/data): the micro V1_01 set and the V1_02 slice."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.data.euroc import EurocSequence, read_groundtruth_csv, read_imu
from mrsim.data.tum import read_tum
from mrsim.errors import DatasetError

CAM0_INTRINSICS = (458.654, 457.296, 367.215, 248.375)
CAM0_DISTORTION = (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05)


@pytest.fixture(scope="module")
def micro(shared_data):
    return EurocSequence(shared_data / "euroc_v101_micro",
                         ground_truth=shared_data / "euroc_gt" / "V1_01_easy_original.txt")


def test_micro_frames_and_cam1_quirk(micro):
    assert micro.name == "euroc_v101_micro" and micro.source == "euroc"
    assert len(micro.frame_t_ns) == 95
    assert micro.dropped_rows == {"cam0": 0, "cam1": 4}
    assert len(micro.stereo_frames()) == 95
    np.testing.assert_array_equal(micro.cam1_t_ns, micro.frame_t_ns)  # pairs share timestamps
    assert micro.frame_t_ns[0] == 1_403_715_273_262_142_976
    assert micro.duration_s == pytest.approx(4.7, abs=1e-6)


def test_micro_images_load_lazily(shared_data, monkeypatch):
    import cv2

    calls = []
    real_imread = cv2.imread
    monkeypatch.setattr(cv2, "imread", lambda *a: calls.append(a) or real_imread(*a))
    seq = EurocSequence(shared_data / "euroc_v101_micro")
    assert calls == []
    img = seq.image(94, cam=1)
    assert len(calls) == 1 and img.shape == (480, 752) and img.dtype == np.uint8
    assert 20 < img.mean() < 235


def test_micro_calibration(micro):
    cam0, cam1 = micro.cam0, micro.cam1
    assert (cam0.fu, cam0.fv, cam0.cu, cam0.cv) == CAM0_INTRINSICS
    assert cam0.distortion == CAM0_DISTORTION and cam0.distortion_model == "radial-tangential"
    assert (cam0.width_px, cam0.height_px, cam0.rate_hz) == (752, 480, 20.0)
    assert cam0.T_B_C[0, 3] == -0.0216401454975 and cam0.T_B_C[1, 1] == 0.0149672133247
    assert (cam1.fu, cam1.cu) == (457.587, 379.999)
    assert micro.T_C0_C1[:3, 3] == pytest.approx([0.110, 0.0, 0.0], abs=0.002)
    R = micro.T_C0_C1[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-6)


def test_micro_imu(micro):
    imu = micro.imu
    assert len(imu) == 29120 and imu.rate_hz == 200.0
    assert np.all(np.diff(imu.t_ns) > 0)
    assert (imu.gyro_noise_density, imu.gyro_random_walk) == (1.6968e-4, 1.9393e-5)
    assert (imu.accel_noise_density, imu.accel_random_walk) == (2.0e-3, 3.0e-3)
    np.testing.assert_array_equal(imu.T_B_S, np.eye(4))
    assert imu.gyro_rad_s[0, 2] == 0.07749261878854824
    assert np.linalg.norm(imu.accel_m_s2[:200].mean(axis=0)) == pytest.approx(9.81, abs=0.3)


def test_micro_ground_truth_starts_late(micro):
    assert micro.ground_truth_offset_s == pytest.approx(1.04, abs=0.01)
    covered = micro.frames_with_ground_truth()
    assert covered[0] == 21 and len(covered) == 74
    T = micro.T_world_cam0(int(covered[0]))
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    with pytest.raises(ValueError, match="outside the trajectory"):
        micro.T_world_cam0(0)


def test_micro_without_ground_truth_says_how_to_give_one(shared_data):
    seq = EurocSequence(shared_data / "euroc_v101_micro" / "mav0")
    assert seq.name == "euroc_v101_micro" and not seq.has_ground_truth
    with pytest.raises(DatasetError, match=r"no ground truth.*ground_truth="):
        _ = seq.ground_truth


def test_slice_gt0_layout_and_imu(shared_data):
    mav0 = shared_data / "euroc_v102_slice" / "mav0"
    gt = read_groundtruth_csv(mav0 / "gt0" / "data.csv")
    assert len(gt) == 3340 and gt.duration_s == pytest.approx(83.475)
    assert gt.t_ns[0] == 1_403_715_524_922_140_000
    np.testing.assert_array_equal(gt.positions_xyz[0], [0.515292, 1.996597, 0.971028])
    q_wxyz = np.array([0.161869, 0.790012, -0.205215, 0.554587])
    np.testing.assert_allclose(gt.quats_xyzw[0], q_wxyz[[1, 2, 3, 0]] / np.linalg.norm(q_wxyz))
    np.testing.assert_array_equal(gt.accel_bias_m_s2[0], [-0.013337, 0.103464, 0.093086])
    # velocities agree with differentiated positions
    v = np.gradient(gt.positions_xyz, (gt.t_ns - gt.t_ns[0]) * 1e-9, axis=0)
    assert np.median(np.linalg.norm(v - gt.velocities_m_s, axis=1)) < 0.02
    # and the poses with the TUM file of the same sequence
    tum = read_tum(shared_data / "euroc_gt" / "V1_02_medium.txt")
    pos, quat = tum.interpolate(gt.t_ns)
    np.testing.assert_allclose(pos, gt.positions_xyz, atol=1e-6)
    np.testing.assert_allclose(np.abs(np.sum(quat * gt.quats_xyzw, axis=1)), 1.0, atol=1e-9)

    imu = read_imu(mav0 / "imu0")  # no sensor.yaml: EuRoC's noise values
    assert len(imu) == 7999 and np.all(np.diff(imu.t_ns) == 5_000_000)
    assert imu.gyro_noise_density == 1.6968e-4
    assert imu.accel_m_s2[0, 0] == 9.218251


def test_slice_is_not_a_camera_sequence(shared_data):
    with pytest.raises(DatasetError, match=r"missing mav0/cam0/data.csv, mav0/cam0/sensor.yaml"):
        EurocSequence(shared_data / "euroc_v102_slice")


def _slerp_reference(q0: np.ndarray, q1: np.ndarray, f: float) -> np.ndarray:
    if np.dot(q0, q1) < 0:
        q1 = -q1
    theta = np.arccos(np.clip(np.dot(q0, q1), -1.0, 1.0))
    return (np.sin((1 - f) * theta) * q0 + np.sin(f * theta) * q1) / np.sin(theta)


def test_ground_truth_interpolation_is_linear_and_slerp(shared_data):
    gt = read_tum(shared_data / "euroc_gt" / "MH_03_medium.txt")
    rng = np.random.default_rng(np.random.SeedSequence(3))
    for k in rng.integers(0, len(gt) - 1, 20):
        f = float(rng.uniform(0.05, 0.95))
        t0, t1 = int(gt.t_ns[k]), int(gt.t_ns[k + 1])
        t = t0 + round(f * (t1 - t0))
        f = (t - t0) / (t1 - t0)
        pos, quat = gt.interpolate([t])
        expected_pos = (1 - f) * gt.positions_xyz[k] + f * gt.positions_xyz[k + 1]
        np.testing.assert_allclose(pos[0], expected_pos, atol=1e-12)
        expected = _slerp_reference(gt.quats_xyzw[k], gt.quats_xyzw[k + 1], f)
        assert abs(np.dot(quat[0], expected)) == pytest.approx(1.0, abs=1e-12)
    # at sample times the samples come back
    pos, quat = gt.interpolate(gt.t_ns[100:103])
    np.testing.assert_allclose(pos, gt.positions_xyz[100:103], atol=1e-12)
    dots = np.sum(quat * gt.quats_xyzw[100:103], axis=1)
    np.testing.assert_allclose(np.abs(dots), 1.0, atol=1e-12)
