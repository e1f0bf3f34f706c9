"""The VIO-like odometry drift model: frame convention, causality, determinism, drift shape,
presets and, on the real EuRoC ground truth, the calibration of the ``vins-mono`` preset."""

from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np
import pytest

from mrsim.errors import ConfigError
from mrsim.geometry import Rz, exp_so3, inv_T, make_T, rotation_angle, tilt_between, yaw_of
from mrsim.robot.odometry import (
    OdometryModel,
    OdometrySimulator,
    odometry_frame,
    simulate_odometry,
)
from tests.conftest import ROOT

# EuRoC's IMU frame has x pointing up; mount the synthetic body the same way.
R_MOUNT = exp_so3(np.array([0.0, -math.pi / 2, 0.0]))


def loop_trajectory(duration_s: float = 120.0, rate_hz: float = 20.0, still_s: float = 0.0):
    """A body flying ellipses (~1 m/s) with a wobble in roll and pitch, EuRoC-mounted IMU.
    Optionally stands still for ``still_s`` at the start. Returns t_s (N,), T_world_body."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    tau = np.clip(t - still_s, 0.0, None)
    xyz = np.stack(
        [
            4.0 * np.cos(0.2 * tau) + 1.0,
            2.0 * np.sin(0.2 * tau) - 2.0,
            1.0 + 0.3 * np.sin(0.5 * tau),
        ],
        axis=1,
    )
    heading = np.arctan2(2.0 * np.cos(0.2 * tau), -4.0 * np.sin(0.2 * tau)) + 0.3
    wobble = 0.1 * np.stack([np.sin(0.7 * tau), np.cos(0.9 * tau), np.zeros_like(tau)], axis=1)
    R = Rz(heading) @ exp_so3(wobble) @ R_MOUNT
    return t, make_T(R, xyz)


def corridor_trajectory(duration_s: float = 300.0, rate_hz: float = 10.0):
    """A body flying down a long corridor at ~1 m/s, weaving gently. t_s (N,), T_world_body."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    xyz = np.stack([t, 0.5 * np.sin(0.3 * t), 1.0 + 0.2 * np.sin(0.5 * t)], axis=1)
    heading = np.arctan2(0.15 * np.cos(0.3 * t), 1.0)
    return t, make_T(Rz(heading) @ R_MOUNT, xyz)


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed))


def gt_in_odom(T_world_body: np.ndarray) -> np.ndarray:
    return inv_T(odometry_frame(T_world_body[0])) @ T_world_body


# --- frame convention -----------------------------------------------------------------------


def test_perfect_preset_is_ground_truth_up_to_the_frame_offset():
    t, T = loop_trajectory(60.0)
    odom = simulate_odometry(OdometryModel.preset("perfect"), t, T, rng())
    np.testing.assert_allclose(odometry_frame(T[0]) @ odom, T, atol=1e-12)
    np.testing.assert_allclose(odom, gt_in_odom(T), atol=1e-12)


def test_odometry_frame_starts_at_the_first_pose_gravity_aligned():
    t, T = loop_trajectory(10.0)
    sim = OdometrySimulator(OdometryModel.preset("vins-mono"), rng())
    first = sim.step(t[0], T[0])
    np.testing.assert_allclose(first[:3, 3], 0.0, atol=1e-12)
    assert yaw_of(first[:3, :3]) == pytest.approx(0.0, abs=1e-9)
    assert tilt_between(first[:3, :3], T[0, :3, :3]) == pytest.approx(0.0, abs=1e-12)
    T_world_odom = sim.T_world_odom
    np.testing.assert_allclose(T_world_odom[:3, :3], Rz(yaw_of(T[0, :3, :3])), atol=1e-12)
    np.testing.assert_allclose(T_world_odom[:3, 3], T[0, :3, 3])


def test_world_offset_is_only_position_and_yaw():
    """Two robots starting at different poses get frames that differ by a translation + yaw."""
    _, T = loop_trajectory(30.0)
    T_a_b = inv_T(odometry_frame(T[0])) @ odometry_frame(T[200])
    assert tilt_between(np.eye(3), T_a_b[:3, :3]) == pytest.approx(0.0, abs=1e-12)
    assert abs(yaw_of(T_a_b[:3, :3])) > 0.1


# --- causality and determinism --------------------------------------------------------------


def test_batch_and_incremental_are_identical():
    t, T = loop_trajectory(30.0)
    model = OdometryModel.preset("poor")
    batch = simulate_odometry(model, t, T, rng(3))
    sim = OdometrySimulator(model, rng(3))
    online = np.stack([sim.step(ti, Ti) for ti, Ti in zip(t, T)])
    np.testing.assert_array_equal(batch, online)


def test_causal_future_poses_do_not_change_the_past():
    t, T = loop_trajectory(40.0)
    model = OdometryModel.preset("vins-mono")
    full = simulate_odometry(model, t, T, rng(1))
    other_future = T.copy()
    other_future[400:, :3, 3] += 5.0  # a different future
    changed = simulate_odometry(model, t, other_future, rng(1))
    prefix = simulate_odometry(model, t[:400], T[:400], rng(1))
    np.testing.assert_array_equal(full[:400], prefix)
    np.testing.assert_array_equal(full[:400], changed[:400])
    assert not np.allclose(full[400:], changed[400:])


def test_same_seed_same_result_other_seed_other_result():
    t, T = loop_trajectory(30.0)
    model = OdometryModel.preset("vins-mono")
    a = simulate_odometry(model, t, T, rng(5))
    np.testing.assert_array_equal(a, simulate_odometry(model, t, T, rng(5)))
    assert not np.allclose(a, simulate_odometry(model, t, T, rng(6)))


def test_step_rejects_time_going_backwards_and_bad_shapes():
    sim = OdometrySimulator(OdometryModel.preset("vins-mono"), rng())
    sim.step(1.0, np.eye(4))
    with pytest.raises(ValueError, match="not after"):
        sim.step(1.0, np.eye(4))
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        sim.step(2.0, np.eye(3))
    with pytest.raises(RuntimeError, match="first step"):
        _ = OdometrySimulator(OdometryModel.preset("vins-mono"), rng()).T_world_odom


# --- drift shape ----------------------------------------------------------------------------


def test_roll_and_pitch_stay_bounded_while_yaw_drifts():
    model = OdometryModel.preset("poor")
    t, T = loop_trajectory(600.0, rate_hz=10.0)
    truth = gt_in_odom(T)
    tilt_deg, yaw_deg = [], []
    for seed in range(8):
        odom = simulate_odometry(model, t, T, rng(seed))
        R_err = odom[:, :3, :3] @ np.swapaxes(truth[:, :3, :3], 1, 2)  # odom-frame error
        tilt_deg.append(np.degrees(tilt_between(odom[:, :3, :3], truth[:, :3, :3])))
        yaw_deg.append(np.degrees(np.abs(yaw_of(R_err))))
    tilt_deg, yaw_deg = np.array(tilt_deg), np.array(yaw_deg)
    sigma_deg = math.degrees(model.tilt_sigma_rad)
    assert tilt_deg.max() < 6 * sigma_deg
    n = tilt_deg.shape[1]
    early, late = tilt_deg[:, n // 4 : n // 2], tilt_deg[:, 3 * n // 4 :]
    assert np.sqrt(np.mean(late**2)) < 1.5 * np.sqrt(np.mean(early**2))  # does not grow
    assert 0.5 * sigma_deg < np.sqrt(np.mean(late**2)) / math.sqrt(2) < 1.5 * sigma_deg
    assert np.median(yaw_deg[:, -1]) > 3 * np.median(yaw_deg[:, n // 10])  # yaw does grow


def test_position_drift_grows_with_distance():
    model = OdometryModel.preset("vins-mono")
    t, T = corridor_trajectory(400.0)
    truth = gt_in_odom(T)
    errors = np.array(
        [
            np.linalg.norm(
                simulate_odometry(model, t, T, rng(s))[:, :3, 3] - truth[:, :3, 3], axis=1
            )
            for s in range(16)
        ]
    )
    rms_at = np.sqrt(np.mean(errors**2, axis=0))[np.linspace(0, len(t) - 1, 5).astype(int)[1:]]
    assert np.all(np.diff(rms_at) > 0), rms_at
    assert rms_at[-1] > 2 * rms_at[0]


def test_a_robot_standing_still_drifts_in_yaw_only():
    model = OdometryModel.preset("vins-mono")
    t, T = loop_trajectory(40.0, still_s=30.0)
    odom = simulate_odometry(model, t, T, rng(2))
    still = t < 30.0
    np.testing.assert_array_equal(odom[still, :3, 3], 0.0)  # no path, no position drift
    yaw_err = np.array([rotation_angle(R) for R in odom[still, :3, :3] @ np.swapaxes(
        gt_in_odom(T)[still, :3, :3], 1, 2)])  # fmt: skip
    assert yaw_err[-1] > 0.0  # the gyro-bias-like drift runs with time


# --- presets and validation -----------------------------------------------------------------


def test_presets_and_default():
    assert set(OdometryModel.preset_names()) >= {"vins-mono", "perfect", "poor"}
    assert OdometryModel.from_spec(None) == OdometryModel.preset("vins-mono")
    assert OdometryModel.from_spec("poor") == OdometryModel.preset("poor")
    perfect = OdometryModel.preset("perfect")
    assert all(getattr(perfect, f) == 0.0 for f in vars(perfect) if not f.endswith("_tau_s"))
    vins, poor = OdometryModel.preset("vins-mono"), OdometryModel.preset("poor")
    assert all(getattr(poor, f) >= getattr(vins, f) for f in vars(vins) if not f.endswith("_tau_s"))


def test_from_spec_overrides_single_fields():
    model = OdometryModel.from_spec({"preset": "perfect", "tilt_sigma_rad": 0.01})
    assert model.tilt_sigma_rad == 0.01
    assert model.yaw_bias_sigma_rad_s == 0.0


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: OdometryModel.preset("vins_mono"), "did you mean 'vins-mono'"),
        (lambda: OdometryModel.from_spec({"tilt_sigma": 0.1}), "did you mean 'tilt_sigma_rad'"),
        (lambda: OdometryModel.from_spec(3), "preset name or a mapping"),
        (lambda: OdometryModel(yaw_bias_sigma_rad_s=-1.0), "odometry.yaw_bias_sigma_rad_s: -1.0"),
        (lambda: OdometryModel(tilt_tau_s=0.0), "odometry.tilt_tau_s: 0.0 .* > 0"),
        (lambda: OdometryModel(tilt_sigma_rad=float("nan")), "tilt_sigma_rad: nan"),
        (lambda: OdometryModel(scale_error_sigma="0.1"), "scale_error_sigma: '0.1'"),
    ],
)
def test_bad_models_are_config_errors_naming_the_field(call, message):
    with pytest.raises(ConfigError, match=message):
        call()


# --- calibration on the real EuRoC ground truth ---------------------------------------------


def load_calibration_script():
    path = ROOT / "benchmarks" / "calibrate_odometry.py"
    spec = importlib.util.spec_from_file_location("calibrate_odometry", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


def test_vins_mono_preset_matches_published_odometry_ate(shared_data):
    """Median SE3-aligned ATE RMSE over 40 seeds within VINS-Mono's published range (medians of
    20 seeds still vary by about +-20 % from one block of seeds to the next)."""
    calib = load_calibration_script()
    results = calib.calibrate(OdometryModel.preset("vins-mono"), shared_data / "euroc_gt", 40)
    for r in results:
        lo, hi = calib.TARGETS_M[r.name]
        assert lo <= np.median(r.ate_rmse_m) <= hi, (r.name, np.median(r.ate_rmse_m))
        # published VIO drift is ~0.2-0.9 % of distance; the yaw-rate drift that MH_01's larger
        # ATE calls for puts MH_01/MH_02 near 1 %
        assert 0.2 <= np.median(r.end_drift_percent) <= 1.2, (r.name, r.end_drift_percent)
