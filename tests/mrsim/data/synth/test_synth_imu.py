"""The synthetic IMU integrates back to the ground truth; its noise follows EuRoC's model."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.data.synth.imu import ImuNoise, ImuTruth, finite_difference_truth, synthesize_imu
from mrsim.data.synth.sequence import _flight_states, make_sequence

GRAVITY = np.array([0.0, 0.0, -9.81])
DT_S = 1.0 / 200


def _exp(w):
    from mrsim.geometry import exp_so3

    return exp_so3(w)


def _angle(R) -> float:
    from mrsim.geometry import rotation_angle

    return float(rotation_angle(R))


def _integrate_gyro(gyro: np.ndarray, R0: np.ndarray) -> np.ndarray:
    """Midpoint integration of body rates: R_{k+1} = R_k exp((w_k + w_{k+1}) / 2 dt)."""
    R = R0.copy()
    for k in range(len(gyro) - 1):
        R = R @ _exp(0.5 * (gyro[k] + gyro[k + 1]) * DT_S)
    return R


def _integrate_accel(accel: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Velocity change over the window: trapezoid of R f + g."""
    a_world = np.einsum("nij,nj->ni", R, accel) + GRAVITY
    return np.sum(0.5 * (a_world[1:] + a_world[:-1]), axis=0) * DT_S


@pytest.fixture(scope="module")
def flight():
    return _flight_states("MH_03", seed=0)  # the most dynamic stand-in


@pytest.fixture(scope="module")
def sequence():
    return make_sequence("MH_03", seed=4)


WINDOWS = [(2.0, 1.0), (30.0, 1.0), (61.3, 1.0), (100.0, 0.5), (120.0, 2.0)]  # (start s, length s)


@pytest.mark.parametrize("start_s,length_s", WINDOWS)
def test_noise_free_imu_integrates_to_the_exact_motion(flight, start_s, length_s):
    _, _, R, vel, truth = flight
    i, j = int(start_s * 200), int((start_s + length_s) * 200)
    R_est = _integrate_gyro(truth.gyro_rad_s[i : j + 1], R[i])
    assert _angle(R_est.T @ R[j]) < 2e-5
    dv = _integrate_accel(truth.specific_force_m_s2[i : j + 1], R[i : j + 1])
    np.testing.assert_allclose(dv, vel[j] - vel[i], atol=2e-4)


@pytest.mark.parametrize("start_s,length_s", WINDOWS)
def test_noisy_imu_integrates_back_to_ground_truth_rotation(sequence, start_s, length_s):
    gt, imu = sequence.ground_truth, sequence.imu
    i, j = int(start_s * 200), int((start_s + length_s) * 200)
    R = gt.poses_at(gt.t_ns[i : j + 1])[:, :3, :3]
    R_raw = _integrate_gyro(imu.gyro_rad_s[i : j + 1], R[0])
    R_unbiased = _integrate_gyro(imu.gyro_rad_s[i : j + 1] - gt.gyro_bias_rad_s[i : j + 1], R[0])
    assert _angle(R_unbiased.T @ R[-1]) < 1e-3 * np.sqrt(length_s) + 1e-4  # white noise only
    assert _angle(R_raw.T @ R[-1]) < 0.01 * length_s + 1e-3  # plus a few mrad/s of bias
    f = imu.accel_m_s2[i : j + 1] - gt.accel_bias_m_s2[i : j + 1]
    dv = _integrate_accel(f, R)
    np.testing.assert_allclose(dv, gt.velocities_m_s[j] - gt.velocities_m_s[i], atol=0.02)


def test_resting_imu_reads_gravity_and_its_bias(sequence):
    gt, imu = sequence.ground_truth, sequence.imu
    rest = slice(0, 200)  # on the take-off table before the hand-held excitation
    np.testing.assert_allclose(gt.velocities_m_s[rest], 0.0, atol=1e-9)
    f = imu.accel_m_s2[rest] - gt.accel_bias_m_s2[rest]
    assert abs(np.linalg.norm(f.mean(axis=0)) - 9.81) < 0.01
    assert f.mean(axis=0)[0] > 9.0  # EuRoC's IMU x axis points up
    np.testing.assert_allclose(
        imu.gyro_rad_s[rest].mean(axis=0), gt.gyro_bias_rad_s[rest].mean(axis=0), atol=6e-4
    )


def test_noise_and_bias_walk_follow_the_euroc_densities():
    n = 200 * 600
    truth = ImuTruth(np.arange(n, dtype=np.int64) * 5_000_000, np.zeros((n, 3)), np.zeros((n, 3)))
    noise = ImuNoise()
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(11)))
    imu, b_g, b_a = synthesize_imu(truth, rng, noise=noise)
    white_g = imu.gyro_rad_s - b_g
    white_a = imu.accel_m_s2 - b_a
    np.testing.assert_allclose(
        white_g.std(axis=0), noise.gyro_noise_density * np.sqrt(200), rtol=0.02
    )
    np.testing.assert_allclose(
        white_a.std(axis=0), noise.accel_noise_density * np.sqrt(200), rtol=0.02
    )
    step_g = np.diff(b_g, axis=0).std()
    np.testing.assert_allclose(step_g, noise.gyro_random_walk * np.sqrt(DT_S), rtol=0.02)
    step_a = np.diff(b_a, axis=0).std()
    np.testing.assert_allclose(step_a, noise.accel_random_walk * np.sqrt(DT_S), rtol=0.02)
    assert (imu.gyro_noise_density, imu.accel_random_walk) == (1.6968e-4, 3.0e-3)


def test_imu_is_deterministic_in_the_seed():
    a, b, c = (make_sequence("MH_01", seed=s, duration_s=5.0).imu for s in (2, 2, 3))
    np.testing.assert_array_equal(a.gyro_rad_s, b.gyro_rad_s)
    np.testing.assert_array_equal(a.accel_m_s2, b.accel_m_s2)
    assert not np.array_equal(a.gyro_rad_s, c.gyro_rad_s)
    assert np.all(np.diff(a.t_ns) == 5_000_000) and a.rate_hz == 200


def test_finite_difference_truth_of_a_known_motion():
    t_s = np.arange(0, 4.0, DT_S)
    t_ns = (t_s * 1e9).round().astype(np.int64)
    w = np.array([0.3, -0.2, 0.5])  # constant body rate, and a circle in x-y
    R = np.array([_exp(w * t) for t in t_s])
    p = np.stack([np.cos(t_s), np.sin(t_s), 0.1 * t_s], axis=1)
    truth = finite_difference_truth(t_ns, R, p, smooth_samples=0.0)
    np.testing.assert_allclose(
        truth.gyro_rad_s[5:-5], np.broadcast_to(w, (len(t_s) - 10, 3)), atol=1e-6
    )
    a_world = np.stack([-np.cos(t_s), -np.sin(t_s), 0 * t_s], axis=1)
    expected = np.einsum("nji,nj->ni", R, a_world - GRAVITY)
    np.testing.assert_allclose(truth.specific_force_m_s2[5:-5], expected[5:-5], atol=1e-3)


def test_imu_along_a_real_ground_truth_integrates_back(shared_data):
    from mrsim.data.tum import read_tum

    gt_real = read_tum(shared_data / "euroc_gt" / "MH_02_easy.txt")
    seq = make_sequence("MH_02", seed=0, duration_s=40.0, trajectory=gt_real)
    gt, imu = seq.ground_truth, seq.imu
    for start_s in (5.0, 20.0, 33.0):
        i, j = int(start_s * 200), int((start_s + 1.0) * 200)
        R = gt.poses_at(gt.t_ns[i : j + 1])[:, :3, :3]
        R_est = _integrate_gyro(imu.gyro_rad_s[i : j + 1] - gt.gyro_bias_rad_s[i : j + 1], R[0])
        assert _angle(R_est.T @ R[-1]) < 2e-3
