"""A 200 Hz IMU synthesised from a trajectory, with EuRoC's noise model (ADIS16448).

Measurements are in the body (= IMU sensor) frame: ``gyro = w_body + b_g + n_g`` and
``accel = R_world_body^T (a_world - g_world) + b_a + n_a`` with ``g_world = (0, 0, -9.81)``.
White noise has the continuous-time densities of EuRoC's ``imu0/sensor.yaml`` (discrete standard
deviation ``density * sqrt(rate)``); the biases start from a small random offset and follow a
random walk (``walk * sqrt(dt)`` per sample). Everything is drawn from the given seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrsim.data.types import ImuData

GRAVITY_WORLD_M_S2 = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class ImuNoise:
    gyro_noise_density: float = 1.6968e-4  # rad/s/sqrt(Hz)
    gyro_random_walk: float = 1.9393e-5  # rad/s^2/sqrt(Hz)
    accel_noise_density: float = 2.0e-3  # m/s^2/sqrt(Hz)
    accel_random_walk: float = 3.0e-3  # m/s^3/sqrt(Hz)
    gyro_bias_sigma: float = 2.0e-3  # spread of the initial gyro bias, rad/s
    accel_bias_sigma: float = 3.0e-2  # spread of the initial accelerometer bias, m/s^2


@dataclass(frozen=True, eq=False)
class ImuTruth:
    """What the IMU measures, without noise: body rates and specific force (N, 3)."""

    t_ns: np.ndarray
    gyro_rad_s: np.ndarray
    specific_force_m_s2: np.ndarray


def specific_force(R_world_body: np.ndarray, accel_world_m_s2: np.ndarray) -> np.ndarray:
    """(N, 3) accelerometer reading without noise: ``R^T (a - g)``."""
    return np.einsum("nji,nj->ni", R_world_body, accel_world_m_s2 - GRAVITY_WORLD_M_S2)


def finite_difference_truth(t_ns: np.ndarray, R_world_body: np.ndarray,
                            positions_xyz: np.ndarray, smooth_samples: float = 2.0) -> ImuTruth:
    """IMU truth of an arbitrary sampled trajectory (e.g. a real ground truth), by central
    differences; positions are Gaussian-smoothed over ``smooth_samples`` first, since twice
    differentiating measured positions amplifies their noise."""
    from scipy.ndimage import gaussian_filter1d
    from scipy.spatial.transform import Rotation

    t_s = (np.asarray(t_ns, dtype=np.int64) - int(t_ns[0])) * 1e-9
    p = np.asarray(positions_xyz, dtype=np.float64)
    if smooth_samples > 0:
        p = gaussian_filter1d(p, smooth_samples, axis=0, mode="nearest")
    vel = np.gradient(p, t_s, axis=0)
    acc = np.gradient(vel, t_s, axis=0)
    n = len(t_s)
    lo, hi = np.maximum(np.arange(n) - 1, 0), np.minimum(np.arange(n) + 1, n - 1)
    dR = np.swapaxes(R_world_body[lo], 1, 2) @ R_world_body[hi]
    gyro = Rotation.from_matrix(dR).as_rotvec() / np.maximum(t_s[hi] - t_s[lo], 1e-9)[:, None]
    return ImuTruth(np.asarray(t_ns, dtype=np.int64), gyro, specific_force(R_world_body, acc))


def synthesize_imu(truth: ImuTruth, rng: np.random.Generator, rate_hz: float = 200.0,
                   noise: ImuNoise = ImuNoise()) -> tuple[ImuData, np.ndarray, np.ndarray]:
    """Noisy, biased IMU samples of ``truth``; also returns the true biases (N, 3) each of
    the gyro (rad/s) and the accelerometer (m/s^2), for the ground-truth state."""
    n = len(truth.t_ns)
    dt = 1.0 / rate_hz
    sqrt_rate = np.sqrt(rate_hz)

    def bias(sigma0, walk):
        steps = rng.normal(size=(n, 3)) * (walk * np.sqrt(dt))
        steps[0] = rng.normal(size=3) * sigma0
        return np.cumsum(steps, axis=0)

    b_g = bias(noise.gyro_bias_sigma, noise.gyro_random_walk)
    b_a = bias(noise.accel_bias_sigma, noise.accel_random_walk)
    gyro = truth.gyro_rad_s + b_g + rng.normal(size=(n, 3)) * noise.gyro_noise_density * sqrt_rate
    accel = (truth.specific_force_m_s2 + b_a
             + rng.normal(size=(n, 3)) * noise.accel_noise_density * sqrt_rate)
    return imu_data(truth.t_ns.copy(), gyro, accel, rate_hz, noise), b_g, b_a


def imu_data(t_ns: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, rate_hz: float,
             noise: ImuNoise = ImuNoise()) -> ImuData:
    """The synthetic IMU's readings with its noise figures (the sensor frame is the body's)."""
    return ImuData(
        t_ns=t_ns, gyro_rad_s=gyro_rad_s, accel_m_s2=accel_m_s2, T_B_S=np.eye(4),
        gyro_noise_density=noise.gyro_noise_density, gyro_random_walk=noise.gyro_random_walk,
        accel_noise_density=noise.accel_noise_density, accel_random_walk=noise.accel_random_walk,
        rate_hz=rate_hz,
    )
