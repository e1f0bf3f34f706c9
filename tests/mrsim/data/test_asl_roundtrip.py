"""write_asl -> EurocSequence round trips: exact images, timestamps, calibration, IMU, GT."""

from __future__ import annotations

import filecmp
import os
from pathlib import Path

import numpy as np
import pytest

from mrsim.data.asl_writer import depth_to_png_units, write_asl
from mrsim.data.euroc import EurocSequence
from mrsim.data.types import ImuData, PinholeCamera, Sequence, Trajectory
from mrsim.errors import ConfigError, DatasetError

T0_NS = 1_403_715_273_262_142_976


def _T_B_C(x_m: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = [[0.0148655429818, -0.999880929698, 0.00414029679422],
                 [0.999557249008, 0.0149672133247, 0.025715529948],
                 [-0.0257744366974, 0.00375618835797, 0.999660727178]]
    T[:3, 3] = [x_m, -0.064676986768, 0.00981073058949]
    return T


class TinySequence(Sequence):
    """A few random stereo frames with depth, a 200 Hz IMU and ground truth starting late."""

    name = "TINY"
    source = "synthetic"
    origin = "test:tiny"

    def __init__(self, n_frames: int = 4, width_px: int = 40, height_px: int = 30, seed: int = 0,
                 with_depth: bool = True, with_velocity: bool = True):
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        common = {"width_px": width_px, "height_px": height_px, "rate_hz": 20.0}
        self.cam0 = PinholeCamera(fu=30.5, fv=30.25, cu=19.5, cv=14.5,
                                  distortion=(-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05),
                                  T_B_C=_T_B_C(-0.0216401454975), **common)
        self.cam1 = PinholeCamera(fu=30.0, fv=29.75, cu=20.0, cv=15.0,
                                  distortion=(0.0, 0.0, 0.0, 0.0), T_B_C=_T_B_C(0.0883), **common)
        self.frame_t_ns = T0_NS + np.arange(n_frames, dtype=np.int64) * 50_000_000
        self._images = rng.integers(0, 256, (2, n_frames, height_px, width_px), dtype=np.uint8)
        depth_m = rng.uniform(0.3, 40.0, (n_frames, height_px, width_px)).astype(np.float32)
        depth_m[:, 0, :3] = np.nan  # no depth there
        self._depth_m = depth_m if with_depth else None
        imu_t_ns = T0_NS + np.arange(n_frames * 10, dtype=np.int64) * 5_000_000
        self.imu = ImuData(t_ns=imu_t_ns, gyro_rad_s=rng.normal(0, 0.1, (len(imu_t_ns), 3)),
                           accel_m_s2=rng.normal(9.81, 0.5, (len(imu_t_ns), 3)),
                           gyro_noise_density=1.6968e-4, accel_random_walk=3.0e-3)
        gt_t_ns = imu_t_ns[7:]  # ground truth starts 35 ms after the first frame
        quats = rng.normal(size=(len(gt_t_ns), 4))
        self.ground_truth = Trajectory(
            gt_t_ns, rng.normal(size=(len(gt_t_ns), 3)), quats,
            velocities_m_s=rng.normal(size=(len(gt_t_ns), 3)) if with_velocity else None,
            gyro_bias_rad_s=rng.normal(0, 1e-3, (len(gt_t_ns), 3)) if with_velocity else None,
            accel_bias_m_s2=rng.normal(0, 1e-2, (len(gt_t_ns), 3)) if with_velocity else None,
        )

    def image(self, index: int, cam: int = 0) -> np.ndarray:
        return self._images[cam, index]

    def depth(self, index: int) -> np.ndarray | None:
        return None if self._depth_m is None else self._depth_m[index]

    @property
    def has_depth(self) -> bool:
        return self._depth_m is not None


def install_fake_synth(monkeypatch) -> None:
    """Stand in for mrsim.data.synth: MH_01..MH_03 as TinySequences (``n_frames`` from duration)."""
    import sys
    import types

    import mrsim.data

    def make_sequence(name: str, seed: int = 0, duration_s: float | None = None):
        n_frames = 4 if duration_s is None else int(duration_s * 20) + 1
        seq = TinySequence(seed=seed, n_frames=n_frames)
        seq.name, seq.origin = name, f"synthetic:{name} (seed {seed})"
        return seq

    fake = types.ModuleType("mrsim.data.synth")
    fake.KNOWN_SEQUENCES = ("MH_01", "MH_02", "MH_03")
    fake.make_sequence = make_sequence
    monkeypatch.setitem(sys.modules, "mrsim.data.synth", fake)
    monkeypatch.setattr(mrsim.data, "synth", fake, raising=False)


def write_tiny(out_dir: Path, **kwargs) -> tuple[TinySequence, Path]:
    seq = TinySequence(**kwargs)
    return seq, write_asl(seq, out_dir)


def _tree_bytes(root: Path) -> dict[str, bytes]:
    files = sorted(p for p in root.rglob("*") if p.is_file())
    return {str(p.relative_to(root)): p.read_bytes() for p in files}


def test_round_trip_is_exact(tmp_path):
    seq, out = write_tiny(tmp_path / "TINY_01_x")
    back = EurocSequence(out)
    assert back.name == "TINY_01_x" and back.source == "euroc"
    assert back.dropped_rows == {"cam0": 0, "cam1": 0}
    np.testing.assert_array_equal(back.frame_t_ns, seq.frame_t_ns)
    assert back.cam0 == seq.cam0 and back.cam1 == seq.cam1
    np.testing.assert_array_equal(back.cam0.T_B_C, seq.cam0.T_B_C)  # bit-exact, not allclose
    for i in range(len(seq.frame_t_ns)):
        for cam in (0, 1):
            np.testing.assert_array_equal(back.image(i, cam), seq.image(i, cam))
    np.testing.assert_array_equal(back.imu.t_ns, seq.imu.t_ns)
    np.testing.assert_array_equal(back.imu.gyro_rad_s, seq.imu.gyro_rad_s)
    np.testing.assert_array_equal(back.imu.accel_m_s2, seq.imu.accel_m_s2)
    assert back.imu.gyro_noise_density == seq.imu.gyro_noise_density
    assert back.imu.accel_random_walk == seq.imu.accel_random_walk
    gt, gt_back = seq.ground_truth, back.ground_truth
    np.testing.assert_array_equal(gt_back.t_ns, gt.t_ns)
    np.testing.assert_array_equal(gt_back.positions_xyz, gt.positions_xyz)
    np.testing.assert_allclose(gt_back.quats_xyzw, gt.quats_xyzw, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(gt_back.velocities_m_s, gt.velocities_m_s)
    np.testing.assert_array_equal(gt_back.gyro_bias_rad_s, gt.gyro_bias_rad_s)
    np.testing.assert_array_equal(gt_back.accel_bias_m_s2, gt.accel_bias_m_s2)
    np.testing.assert_array_equal(back.frames_with_ground_truth(), [1, 2, 3])


def test_depth_round_trip_to_the_millimetre(tmp_path):
    seq, out = write_tiny(tmp_path / "d")
    back = EurocSequence(out)
    assert back.has_depth
    for i in range(len(seq.frame_t_ns)):
        d, d_back = seq.depth(i), back.depth(i)
        assert d_back.dtype == np.float32
        np.testing.assert_array_equal(np.isnan(d_back), np.isnan(d))
        ok = ~np.isnan(d)
        assert np.abs(d_back[ok] - d[ok]).max() <= 0.0005 + 1e-5  # 0.5 mm + float32
    # what is read back is written back exactly
    np.testing.assert_array_equal(depth_to_png_units(back.depth(0), 0.001),
                                  depth_to_png_units(seq.depth(0), 0.001))


def test_depth_out_of_range_means_no_depth():
    units = depth_to_png_units(np.array([np.nan, -1.0, 0.0, 0.0004, 1.2344, 65.535, 70.0]), 0.001)
    np.testing.assert_array_equal(units, [0, 0, 0, 0, 1234, 65535, 0])


def test_same_input_gives_byte_identical_folders(tmp_path):
    _, a = write_tiny(tmp_path / "a")
    _, b = write_tiny(tmp_path / "b")
    files_a, files_b = _tree_bytes(a), _tree_bytes(b)
    assert len(files_a) > 10 and files_a == files_b
    _, c = write_tiny(tmp_path / "c", seed=1)
    assert _tree_bytes(c) != files_a


def test_unknown_velocities_are_differentiated_and_biases_zero(tmp_path):
    seq, out = write_tiny(tmp_path / "v", with_velocity=False)
    gt = EurocSequence(out).ground_truth
    t_s = (gt.t_ns - gt.t_ns[0]) * 1e-9
    np.testing.assert_allclose(gt.velocities_m_s, np.gradient(seq.ground_truth.positions_xyz, t_s,
                                                              axis=0))
    assert not gt.gyro_bias_rad_s.any() and not gt.accel_bias_m_s2.any()


def test_duration_clips_frames_imu_and_ground_truth(tmp_path):
    seq = TinySequence(n_frames=6)
    back = EurocSequence(write_asl(seq, tmp_path / "clip", duration_s=0.1))
    np.testing.assert_array_equal(back.frame_t_ns, seq.frame_t_ns[:3])
    assert back.imu.t_ns[-1] <= seq.frame_t_ns[2] and len(back.imu) == 21
    assert back.ground_truth.t_end_ns <= seq.frame_t_ns[2]
    with pytest.raises(ConfigError, match="duration_s"):
        write_asl(seq, tmp_path / "bad", duration_s=0)


def test_no_images_keeps_frame_lists(tmp_path):
    seq = TinySequence()
    back = EurocSequence(write_asl(seq, tmp_path / "noimg", images=False, depth=False))
    assert not back.images_present and not back.has_depth
    np.testing.assert_array_equal(back.frame_t_ns, seq.frame_t_ns)
    assert not (tmp_path / "noimg" / "mav0" / "cam0" / "data").exists()
    with pytest.raises(DatasetError, match=r"cam0/data/\d+\.png \(missing\)"):
        back.image(0)


def test_interrupted_write_leaves_nothing_that_looks_complete(tmp_path):
    def interrupt(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_asl(TinySequence(), tmp_path / "out", progress=interrupt)
    assert os.listdir(tmp_path) == []


def test_existing_folder_is_kept_unless_overwrite(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(DatasetError, match="already exists"):
        write_asl(TinySequence(), out)
    assert (out / "keep.txt").exists()
    write_asl(TinySequence(), out, overwrite=True)
    assert not (out / "keep.txt").exists() and EurocSequence(out).name == "out"
    assert sorted(os.listdir(tmp_path)) == ["out"]


def test_progress_reports_every_frame(tmp_path):
    calls = []
    write_asl(TinySequence(n_frames=3), tmp_path / "p", progress=lambda d, t: calls.append((d, t)))
    assert calls == [(1, 3), (2, 3), (3, 3)]


def test_real_micro_round_trip_copies_png_bytes(shared_data, tmp_path):
    gt = shared_data / "euroc_gt" / "V1_01_easy_original.txt"
    seq = EurocSequence(shared_data / "euroc_v101_micro", ground_truth=gt)
    back = EurocSequence(write_asl(seq, tmp_path / "V1_01_easy", duration_s=1.5))
    assert back.name == "V1_01" and len(back.frame_t_ns) == 31
    assert back.dropped_rows == {"cam0": 0, "cam1": 0}  # the writer leaves out the PNG-less rows
    for i in range(31):
        for cam in (0, 1):
            assert filecmp.cmp(seq.image_path(i, cam), back.image_path(i, cam), shallow=False)
    assert back.cam0 == seq.cam0 and back.cam1 == seq.cam1
    assert back.ground_truth.t_start_ns == seq.ground_truth.t_start_ns
    assert back.ground_truth.t_end_ns <= int(seq.frame_t_ns[30])
    # a clip that ends before the ground truth starts has none
    early = EurocSequence(write_asl(seq, tmp_path / "early", duration_s=0.5))
    assert not early.has_ground_truth


def test_synthetic_round_trip(tmp_path):
    from mrsim.data.synth import make_sequence

    seq = make_sequence("MH_01", seed=0, duration_s=0.2)
    back = EurocSequence(write_asl(seq, tmp_path / "MH_01"))
    assert back.name == "MH_01" and back.has_depth and len(back.frame_t_ns) == 5
    np.testing.assert_array_equal(back.frame_t_ns, seq.frame_t_ns)
    assert back.cam0 == seq.cam0 and back.cam1 == seq.cam1
    for i in range(len(seq.frame_t_ns)):
        np.testing.assert_array_equal(back.image(i, 0), seq.image(i, 0))
        np.testing.assert_array_equal(back.image(i, 1), seq.image(i, 1))
    for i in (0, 4):
        d, d_back = seq.depth(i), back.depth(i)
        valid = np.isfinite(d) & (d >= 0.0005) & (d <= 65.535)  # what 16-bit millimetres hold
        assert valid.mean() > 0.5
        np.testing.assert_array_equal(np.isnan(d_back), ~valid)
        assert np.abs(d_back[valid] - d[valid]).max() <= 0.0005 + 1e-5  # 0.5 mm + float32
    np.testing.assert_array_equal(back.imu.t_ns, seq.imu.t_ns)
    np.testing.assert_array_equal(back.imu.gyro_rad_s, seq.imu.gyro_rad_s)
    np.testing.assert_array_equal(back.ground_truth.t_ns, seq.ground_truth.t_ns)
    np.testing.assert_array_equal(back.ground_truth.positions_xyz, seq.ground_truth.positions_xyz)
    np.testing.assert_array_equal(back.ground_truth.velocities_m_s, seq.ground_truth.velocities_m_s)
    np.testing.assert_array_equal(back.ground_truth.gyro_bias_rad_s,
                                  seq.ground_truth.gyro_bias_rad_s)
