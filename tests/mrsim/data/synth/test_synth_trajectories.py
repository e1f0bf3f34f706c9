"""The MH_01..MH_05 stand-in flights: real-sequence statistics, smoothness, free space, loops."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.data.synth import layout
from mrsim.data.synth.trajectories import PLANS, SmoothFlight
from mrsim.data.synth.world import WORLD_SEED

# Figures of the real EuRoC Machine Hall ground truth: duration s, path m, height range m,
# mean speed m/s, 90th percentile speed m/s
REAL = {
    "MH_01": (181.9, 80.6, (-1.27, 1.17), 0.44, 0.80),
    "MH_02": (150.0, 73.5, (-1.05, 1.31), 0.49, 0.88),
    "MH_03": (131.5, 130.9, (-0.79, 1.19), 1.00, 1.96),
    "MH_04": (99.5, 91.7, (0.57, 3.88), 0.93, 1.73),
    "MH_05": (111.0, 97.6, (0.45, 3.80), 0.88, 1.52),
}
REAL_START_XYZ = (4.6, -1.8, 0.6)
RATE_HZ = 200


def _sample(name: str, seed: int = 0, rate_hz: float = RATE_HZ):
    f = SmoothFlight(PLANS[name], seed)
    t = np.arange(0.0, f.duration_s + 1e-9, 1.0 / rate_hz)
    return f, t, f.position(t)


@pytest.fixture(scope="module")
def boxes():
    return layout.hall_layout(WORLD_SEED)


@pytest.mark.parametrize("name", sorted(REAL))
def test_flight_matches_the_real_sequence_statistics(name):
    duration_s, length_m, (z_lo, z_hi), v_mean, v_p90 = REAL[name]
    f, t, p = _sample(name)
    assert abs(t[-1] - duration_s) <= 0.05 * duration_s
    length = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
    assert abs(length - length_m) <= 0.15 * length_m, f"path {length:.1f} m, real {length_m} m"
    assert abs(p[:, 2].min() - z_lo) < 0.35 and abs(p[:, 2].max() - z_hi) < 0.35
    speed = np.linalg.norm(f.velocity(t), axis=1)
    assert abs(speed.mean() - v_mean) <= 0.25 * v_mean
    assert abs(np.percentile(speed, 90) - v_p90) <= 0.25 * v_p90
    assert 0.05 < np.mean(speed < 0.1) < 0.25  # resting, hovering and turning, like the real ones


def test_all_flights_start_in_one_take_off_area():
    starts = np.array([_sample(n, seed, rate_hz=1)[2][0] for n in PLANS for seed in (0, 1, 7)])
    pairwise = np.linalg.norm(starts[:, None] - starts[None], axis=2)
    assert pairwise.max() < 1.0
    assert np.linalg.norm(starts - REAL_START_XYZ, axis=1).max() < 0.5
    for n in PLANS:  # and land back there
        assert np.linalg.norm(_sample(n, 0, rate_hz=1)[2][-1] - REAL_START_XYZ) < 0.5


@pytest.mark.parametrize("name", sorted(PLANS))
def test_flight_stays_in_free_space(name, boxes):
    _, _, p = _sample(name, seed=3, rate_hz=50)
    others = tuple(b for b in boxes if b.kind != "platform")
    assert layout.box_clearance_m(p, others).min() > 0.3
    platform = next(b for b in boxes if b.kind == "platform")
    above = np.all(
        (p[:, :2] >= np.array(platform.min_xyz[:2]) - 0.3)
        & (p[:, :2] <= np.array(platform.max_xyz[:2]) + 0.3),
        axis=1,
    )
    assert p[above, 2].min() >= platform.max_xyz[2] + 0.25  # resting on its legs, never below


@pytest.mark.parametrize("name", ["MH_01", "MH_03"])
def test_flight_is_smooth_and_self_consistent(name):
    f, t, p = _sample(name)
    v, a = f.velocity(t), f.acceleration(t)
    dt = 1.0 / RATE_HZ
    np.testing.assert_allclose(np.gradient(p, dt, axis=0)[1:-1], v[1:-1], atol=2e-3)
    np.testing.assert_allclose(np.gradient(v, dt, axis=0)[1:-1], a[1:-1], atol=5e-3)
    assert np.abs(np.diff(a, axis=0)).max() < 0.2  # continuous acceleration (C2)
    assert np.linalg.norm(a, axis=1).max() < 6.0
    R = f.rotation(t[::20])
    np.testing.assert_allclose(
        R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    w = np.linalg.norm(f.body_rate(t), axis=1)
    assert np.abs(np.diff(w)).max() < 0.2 and w.max() < 2.0


def test_camera_looks_ahead_and_down_like_the_vi_sensor():
    f, t, _ = _sample("MH_02", rate_hz=10)
    R = f.rotation(t)
    up_body_x = R[:, 2, 0]  # body x (IMU x) is about up
    optical_axis_z = R[:, 2, 2]  # body z is the camera's viewing direction
    assert up_body_x.min() > 0.8
    elevation = np.degrees(np.arcsin(optical_axis_z))
    assert -30 < np.median(elevation) < -12


def test_flights_are_deterministic_in_the_seed():
    a, b, c = (_sample("MH_03", seed, rate_hz=20)[2] for seed in (5, 5, 6))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.02


def _views(name: str, seed: int = 0, rate_hz: float = 2.0):
    f, t, p = _sample(name, seed, rate_hz)
    R = f.rotation(t)
    return t, p, R[:, :, 2]  # camera centre (~ body) and optical axis


def _revisits(a, b, min_gap_s=None, max_dist_m=1.0, max_angle_deg=25.0) -> int:
    (ta, pa, za), (tb, pb, zb) = a, b
    close = np.linalg.norm(pa[:, None] - pb[None], axis=2) < max_dist_m
    aligned = za @ zb.T > np.cos(np.radians(max_angle_deg))
    pair = close & aligned
    airborne_a = np.linalg.norm(pa[:, :2] - REAL_START_XYZ[:2], axis=1) > 1.5
    airborne_b = np.linalg.norm(pb[:, :2] - REAL_START_XYZ[:2], axis=1) > 1.5
    pair &= airborne_a[:, None] & airborne_b[None]
    if min_gap_s is not None:
        pair &= np.abs(ta[:, None] - tb[None]) > min_gap_s
    return int(pair.sum())


@pytest.mark.parametrize("name", sorted(PLANS))
def test_each_flight_revisits_places_from_similar_poses(name):
    v = _views(name)
    assert _revisits(v, v, min_gap_s=20.0) >= 10  # intra-robot loop closures are possible


@pytest.mark.parametrize(
    "a,b",
    [
        ("MH_01", "MH_02"),
        ("MH_01", "MH_03"),
        ("MH_02", "MH_03"),
        ("MH_04", "MH_05"),
        ("MH_03", "MH_04"),
        ("MH_01", "MH_05"),
    ],
)
def test_flights_overlap_each_other(a, b):
    assert _revisits(_views(a), _views(b, seed=1)) >= 10  # inter-robot loop closures too


def test_real_figures_agree_with_the_ground_truth_files(shared_data):
    from mrsim.data.tum import read_tum

    files = {
        "MH_01": "MH_01_easy",
        "MH_02": "MH_02_easy",
        "MH_03": "MH_03_medium",
        "MH_04": "MH_04_difficult",
        "MH_05": "MH_05_difficult",
    }
    for name, stem in files.items():
        gt = read_tum(shared_data / "euroc_gt" / f"{stem}.txt")
        duration_s, length_m, (z_lo, _), v_mean, _ = REAL[name]
        assert abs(gt.duration_s - duration_s) < 1.0 and abs(gt.path_length_m - length_m) < 0.5
        assert abs(gt.positions_xyz[:, 2].min() - z_lo) < 0.02
        assert np.linalg.norm(gt.positions_xyz[0] - REAL_START_XYZ) < 0.3
        speed = np.linalg.norm(np.diff(gt.positions_xyz, axis=0), axis=1) / np.diff(gt.t_ns * 1e-9)
        assert abs(speed.mean() - v_mean) < 0.05
        assert PLANS[name].duration_s == duration_s and PLANS[name].path_length_m == length_m
