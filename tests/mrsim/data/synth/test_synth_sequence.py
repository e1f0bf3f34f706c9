"""``make_sequence``: the public API, determinism, caching, and geometry the images obey.

These tests pin the ``easy`` world (world v1, kept bit-identical); the calibrated appearances
are tested in ``test_synth_appearance.py``."""

from __future__ import annotations

import gc

import numpy as np
import pytest

import functools

from mrsim.data.synth import KNOWN_SEQUENCES, SyntheticSequence
from mrsim.data.synth import make_sequence as _make_sequence
from mrsim.data.synth.sequence import T_B_C0, T_B_C1
from mrsim.data.types import Sequence, Trajectory
from mrsim.errors import ConfigError, DatasetError

make_sequence = functools.partial(_make_sequence, appearance="easy")


@pytest.fixture(scope="module")
def mh01():
    return make_sequence("MH_01", seed=0)


@pytest.fixture(scope="module")
def orb():
    import cv2

    return cv2.ORB_create(nfeatures=1000)


# -- API ------------------------------------------------------------------------------------


def test_known_sequences_include_the_machine_hall():
    assert set(KNOWN_SEQUENCES) >= {"MH_01", "MH_02", "MH_03", "MH_04", "MH_05"}


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(
        DatasetError, match=r"unknown synthetic sequence 'MH_06'.*known: MH_01, MH_02"
    ):
        make_sequence("MH_06")
    with pytest.raises(DatasetError, match="did you mean 'MH_01'"):
        make_sequence("mh_01")


@pytest.mark.parametrize("bad", [0.0, -2.0, float("nan")])
def test_duration_must_be_positive(bad):
    with pytest.raises(ConfigError, match="duration_s"):
        make_sequence("MH_01", duration_s=bad)


@pytest.mark.parametrize("bad", [-1, 1.5, "3", True])
def test_seed_must_be_a_non_negative_integer(bad):
    with pytest.raises(ConfigError, match="seed"):
        make_sequence("MH_01", seed=bad)


def test_sequence_has_euroc_geometry_and_rates(mh01):
    s = mh01
    assert isinstance(s, SyntheticSequence) and isinstance(s, Sequence)
    assert s.name == "MH_01" and s.source == "synthetic"
    assert s.origin == "synthetic:MH_01 (world v1, seed 0)"
    for cam in (s.cam0, s.cam1):
        assert (cam.width_px, cam.height_px) == (752, 480)
        assert (cam.fu, cam.fv, cam.cu, cam.cv) == (458.654, 457.296, 367.215, 248.375)
        assert cam.distortion == (0.0, 0.0, 0.0, 0.0) and not cam.is_distorted
        assert cam.rate_hz == 20.0
    np.testing.assert_array_equal(s.cam0.T_B_C, T_B_C0)
    np.testing.assert_array_equal(s.cam1.T_B_C, T_B_C1)
    assert abs(np.linalg.norm(s.T_C0_C1[:3, 3]) - 0.11) < 0.005
    assert np.all(np.diff(s.frame_t_ns) == 50_000_000)
    assert abs(s.duration_s - 181.9) < 0.05
    assert np.all(np.diff(s.imu.t_ns) == 5_000_000)
    np.testing.assert_array_equal(s.imu.t_ns, s.ground_truth.t_ns)
    np.testing.assert_array_equal(s.ground_truth.t_ns[::10], s.frame_t_ns)
    gt = s.ground_truth
    assert (
        gt.velocities_m_s.shape
        == gt.gyro_bias_rad_s.shape
        == gt.accel_bias_m_s2.shape
        == (len(gt), 3)
    )
    assert s.has_depth and len(s.frames_with_ground_truth()) == len(s.frame_t_ns)


def test_duration_keeps_the_first_seconds_of_the_same_sequence(mh01):
    short = make_sequence("MH_01", seed=0, duration_s=3.0)
    n = len(short.frame_t_ns)
    assert n == 61 and abs(short.duration_s - 3.0) < 1e-9
    np.testing.assert_array_equal(short.frame_t_ns, mh01.frame_t_ns[:n])
    np.testing.assert_array_equal(short.imu.gyro_rad_s, mh01.imu.gyro_rad_s[: len(short.imu)])
    np.testing.assert_array_equal(
        short.ground_truth.positions_xyz, mh01.ground_truth.positions_xyz[: len(short.ground_truth)]
    )
    np.testing.assert_array_equal(short.image(40), mh01.image(40))


def test_images_and_depth(mh01):
    i = 1200
    g0, g1, d = mh01.image(i, 0), mh01.image(i, 1), mh01.depth(i)
    assert g0.dtype == g1.dtype == np.uint8 and g0.shape == g1.shape == (480, 752)
    assert d.dtype == np.float32 and d.shape == (480, 752)
    assert np.isfinite(d).all() and d.min() > 0.05 and d.max() < 40
    assert not np.array_equal(g0, g1)
    assert g0.std() > 25
    with pytest.raises(IndexError):
        mh01.image(len(mh01.frame_t_ns))
    with pytest.raises(ValueError):
        mh01.image(0, 2)


def test_render_at_a_frame_time_gives_that_frame(mh01):
    i = 777
    grey, depth = mh01.render_at(int(mh01.frame_t_ns[i]))
    np.testing.assert_array_equal(grey, mh01.image(i))
    np.testing.assert_array_equal(depth, mh01.depth(i))
    between, _ = mh01.render_at(int(mh01.frame_t_ns[i]) + 25_000_000)
    assert not np.array_equal(between, grey)


def test_render_any_pose(mh01):
    T = mh01.T_world_cam(900)
    a, da = mh01.render(T)
    b, _ = mh01.render(T)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(da, mh01.depth(900))  # same geometry, nominal exposure
    assert abs(float(a.astype(float).mean()) - float(mh01.image(900).astype(float).mean())) < 40


def test_frames_are_deterministic_in_the_seed(tmp_path, monkeypatch):
    monkeypatch.setenv("MRSIM_FRAME_CACHE_MB", "0")  # really render both times
    a, b = (
        make_sequence("MH_02", seed=3, duration_s=4),
        make_sequence("MH_02", seed=3, duration_s=4),
    )
    c = make_sequence("MH_02", seed=4, duration_s=4)
    for i in (0, 75):
        np.testing.assert_array_equal(a.image(i), b.image(i))
        np.testing.assert_array_equal(a.image(i, 1), b.image(i, 1))
        np.testing.assert_array_equal(a.depth(i), b.depth(i))
    assert not np.array_equal(a.image(0), c.image(0))  # sensor noise and exposure


def test_frames_come_back_from_the_cache_without_rendering(tmp_path, monkeypatch):
    from mrsim.data.synth import render

    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    seq = make_sequence("MH_05", seed=1, duration_s=2)
    first = seq.image(30)
    del seq  # a frame asked for on its own is written when it leaves memory
    gc.collect()
    assert len(list((tmp_path / "synth-frames").rglob("*.frame"))) == 1

    def refuse(self, T):
        raise AssertionError("rendered although cached")

    monkeypatch.setattr(render.Renderer, "render", refuse)
    again = make_sequence("MH_05", seed=1, duration_s=2)
    np.testing.assert_array_equal(again.image(30), first)
    with pytest.raises(AssertionError, match="rendered although cached"):
        again.depth(30)  # depth is re-rendered, never cached


def test_image_then_depth_renders_once(monkeypatch):
    from mrsim.data.synth import render

    monkeypatch.setenv("MRSIM_FRAME_CACHE_MB", "0")
    calls = []
    original = render.Renderer.render
    monkeypatch.setattr(
        render.Renderer, "render", lambda self, T: calls.append(1) or original(self, T)
    )
    s = make_sequence("MH_01", seed=0, duration_s=2)
    s.image(10)
    s.depth(10)
    s.image(10)
    assert len(calls) == 1
    s.image(10, 1)  # cam1 only when asked
    assert len(calls) == 2


# -- along a given trajectory -----------------------------------------------------------------


def _straight_line(t0_ns=5_000_000_000, seconds=2.0) -> Trajectory:
    from scipy.spatial.transform import Rotation

    t = t0_ns + np.arange(0, int(seconds * 100) + 1) * 10_000_000
    s = (t - t0_ns) * 1e-9
    pos = np.stack([4.4 - 0.3 * s, 0.5 + 0.3 * s, np.full_like(s, 1.0)], axis=1)
    R_world_body = np.array(
        [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]
    )  # x up, z along +x
    quats = Rotation.from_matrix(np.repeat(R_world_body[None], len(t), axis=0)).as_quat()
    return Trajectory(t, pos, quats)


def test_render_along_a_given_trajectory():
    tr = _straight_line()
    s = make_sequence("hall-line", seed=2, trajectory=tr)
    assert s.name == "hall-line" and "trajectory" in s.origin
    assert s.frame_t_ns[0] == tr.t_start_ns and np.all(np.diff(s.frame_t_ns) == 50_000_000)
    assert len(s.frame_t_ns) == 41
    np.testing.assert_allclose(
        s.ground_truth.pose_at(s.frame_t_ns[7]), tr.pose_at(s.frame_t_ns[7]), atol=1e-9
    )
    assert s.image(20).std() > 20
    np.testing.assert_allclose(s.ground_truth.velocities_m_s[50], [-0.3, 0.3, 0.0], atol=1e-6)
    np.testing.assert_allclose(
        s.imu.accel_m_s2.mean(axis=0) - s.ground_truth.accel_bias_m_s2.mean(axis=0),
        [9.81, 0, 0],
        atol=0.02,
    )
    with pytest.raises(DatasetError, match="trajectory"):
        make_sequence("x", trajectory=_straight_line(seconds=0.05))


def test_render_along_the_real_ground_truth(shared_data, orb):
    from mrsim.data.tum import read_tum

    gt = read_tum(shared_data / "euroc_gt" / "MH_03_medium.txt")
    s = make_sequence("MH_03", seed=0, duration_s=60, trajectory=gt)
    counts = [len(orb.detect(s.image(i), None)) for i in range(0, len(s.frame_t_ns), 150)]
    assert min(counts) >= 500


# -- what the images obey -------------------------------------------------------------------


def test_orb_finds_500_keypoints_across_the_flights(orb):
    counts = []
    for name in ("MH_01", "MH_02", "MH_03", "MH_04", "MH_05"):
        s = make_sequence(name, seed=0)
        for i in np.linspace(0, len(s.frame_t_ns) - 1, 4).astype(int):
            counts.append(len(orb.detect(s.image(int(i)), None)))
    assert min(counts) >= 500, counts


def _orb_matches(orb, img_a, img_b):
    """Cross-checked ORB matches among keypoints of the two finest pyramid levels."""
    import cv2

    ka, da = orb.detectAndCompute(img_a, None)
    kb, db = orb.detectAndCompute(img_b, None)
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(da, db)
    keep = [
        m
        for m in matches
        if ka[m.queryIdx].octave <= 1 and kb[m.trainIdx].octave <= 1 and m.distance < 40
    ]
    pa = np.array([ka[m.queryIdx].pt for m in keep])
    pb = np.array([kb[m.trainIdx].pt for m in keep])
    return pa, pb


def _epipolar_px(pa, pb, K_a, K_b, T_a_b) -> np.ndarray:
    """Symmetric distance (px) of each match to the epipolar lines of the relative pose."""
    R, t = T_a_b[:3, :3], T_a_b[:3, 3]
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    F = np.linalg.inv(K_a).T @ tx @ R @ np.linalg.inv(K_b)
    xa, xb = np.c_[pa, np.ones(len(pa))], np.c_[pb, np.ones(len(pb))]
    la, lb = xb @ F.T, xa @ F
    da = np.abs(np.sum(xa * la, 1)) / np.hypot(la[:, 0], la[:, 1])
    db = np.abs(np.sum(xb * lb, 1)) / np.hypot(lb[:, 0], lb[:, 1])
    return 0.5 * (da + db)


PAIRS = [("MH_01", 1200, 1205), ("MH_03", 1500, 1503), ("MH_04", 900, 906)]


@pytest.mark.parametrize("name,ia,ib", PAIRS)
def test_orb_matches_obey_the_ground_truth_epipolar_geometry(name, ia, ib, orb):
    s = make_sequence(name, seed=0)
    T_a_b = np.linalg.inv(s.T_world_cam(ia)) @ s.T_world_cam(ib)
    assert np.linalg.norm(T_a_b[:3, 3]) > 0.03  # a real baseline
    pa, pb = _orb_matches(orb, s.image(ia), s.image(ib))
    assert len(pa) > 80
    err = _epipolar_px(pa, pb, s.cam0.K, s.cam0.K, T_a_b)
    assert np.median(err) < 0.5 and np.mean(err < 1.0) > 0.8


@pytest.mark.parametrize("name,ia,ib", PAIRS)
def test_depth_and_ground_truth_reproject_matches(name, ia, ib, orb):
    s = make_sequence(name, seed=0)
    pa, pb = _orb_matches(orb, s.image(ia), s.image(ib))
    depth = s.depth(ia)
    z = depth[np.rint(pa[:, 1]).astype(int), np.rint(pa[:, 0]).astype(int)]
    K = s.cam0.K
    X_a = (np.c_[pa, np.ones(len(pa))] @ np.linalg.inv(K).T) * z[:, None]
    T_b_a = np.linalg.inv(s.T_world_cam(ib)) @ s.T_world_cam(ia)
    X_b = X_a @ T_b_a[:3, :3].T + T_b_a[:3, 3]
    uv = X_b @ K.T
    err = np.linalg.norm(uv[:, :2] / uv[:, 2:3] - pb, axis=1)
    assert np.median(err) < 1.0 and np.mean(err < 2.0) > 0.85


def test_stereo_matches_obey_the_stereo_extrinsics(mh01, orb):
    pa, pb = _orb_matches(orb, mh01.image(1500, 0), mh01.image(1500, 1))
    err = _epipolar_px(pa, pb, mh01.cam0.K, mh01.cam1.K, mh01.T_C0_C1)
    assert len(pa) > 80 and np.median(err) < 0.5


def test_depth_back_projects_onto_the_hall_surfaces(mh01):
    from mrsim.data.synth.world import build_world

    world = build_world()
    rng = np.random.default_rng(0)
    for i in (300, 2100):
        depth = mh01.depth(i)
        u, v = rng.integers(0, 752, 400), rng.integers(0, 480, 400)
        rays = np.stack(
            [(u - mh01.cam0.cu) / mh01.cam0.fu, (v - mh01.cam0.cv) / mh01.cam0.fv, np.ones(400)],
            axis=1,
        )
        X_cam = rays * depth[v, u, None]
        T = mh01.T_world_cam(i)
        X_world = X_cam @ T[:3, :3].T + T[:3, 3]
        off_surface_m = np.abs(world.clearance_m(X_world))
        assert np.mean(off_surface_m < 1e-4) > 0.97  # on a face, up to float32 rounding
        pixel_m = depth[v, u] / mh01.cam0.fu  # a face's edge pixels may overhang by a pixel
        assert np.all(off_surface_m < 1.5 * pixel_m + 1e-4)


def test_frames_read_with_their_depth_are_not_written(tmp_path, monkeypatch):
    """The feature path (image, then depth) renders again for the depth next time anyway, so
    its frames are never persisted; frames read alone are, once they leave the memory."""
    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path))
    seq = make_sequence("MH_05", seed=1, duration_s=2)
    for i in range(8):  # more than the frames kept in memory
        seq.image(i)
        seq.depth(i)
    seq.image(20)
    seq.image(21, 1)
    frames = tmp_path / "synth-frames"
    assert not frames.exists()
    for i in range(22, 30):  # pushes 20 and 21 out of the memory
        seq.image(i)
        seq.depth(i)
    assert len(list(frames.rglob("*.frame"))) == 2
    del seq
    gc.collect()
    assert len(list(frames.rglob("*.frame"))) == 2
    again = make_sequence("MH_05", seed=1, duration_s=2)
    assert again._cache().get(again._frame_key(21, 1), (480, 752)) is not None
