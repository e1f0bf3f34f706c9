"""TUM trajectory files: exact timestamps, all eleven EuRoC ground truths, write/read, errors."""

from __future__ import annotations

import os

import numpy as np
import pytest

from mrsim.data.tum import (
    ns_to_seconds_text,
    read_tum,
    seconds_text_to_ns,
    write_trajectory_tum,
    write_tum,
)
from mrsim.data.types import Trajectory
from mrsim.errors import DatasetError

EUROC_SEQUENCES = ("MH_01_easy", "MH_02_easy", "MH_03_medium", "MH_04_difficult",
                   "MH_05_difficult", "V1_01_easy", "V1_02_medium", "V1_03_difficult",
                   "V2_01_easy", "V2_02_medium", "V2_03_difficult")


@pytest.mark.parametrize(
    "text, t_ns",
    [
        ("1403636580.83856", 1_403_636_580_838_560_000),
        ("1403636580.838560001", 1_403_636_580_838_560_001),
        ("1403636580.8385600015", 1_403_636_580_838_560_002),  # rounds half up
        ("12", 12_000_000_000),
        ("-0.5", -500_000_000),
        ("1.5e+00", 1_500_000_000),
    ],
)
def test_seconds_text_to_ns_is_exact(text, t_ns):
    assert seconds_text_to_ns(text) == t_ns


def test_ns_to_seconds_text_inverts():
    for t_ns in (0, 1, 999_999_999, 1_403_636_580_838_560_001, -1_500_000_000):
        assert seconds_text_to_ns(ns_to_seconds_text(t_ns)) == t_ns
    assert ns_to_seconds_text(1_403_636_580_838_560_000) == "1403636580.838560000"


@pytest.mark.parametrize("name", EUROC_SEQUENCES)
def test_reads_every_euroc_ground_truth(shared_data, name):
    traj = read_tum(shared_data / "euroc_gt" / f"{name}.txt")
    assert len(traj) > 2000
    assert np.all(np.diff(traj.t_ns) > 0)
    np.testing.assert_allclose(np.linalg.norm(traj.quats_xyzw, axis=1), 1.0, atol=1e-12)
    assert 80.0 < traj.duration_s < 190.0


@pytest.mark.parametrize(
    "name, duration_s, length_m",
    [("MH_01_easy", 181.9, 80.6), ("MH_02_easy", 150.0, 73.5), ("MH_03_medium", 131.5, 130.9)],
)
def test_machine_hall_durations_and_lengths(shared_data, name, duration_s, length_m):
    traj = read_tum(shared_data / "euroc_gt" / f"{name}.txt")
    assert traj.duration_s == pytest.approx(duration_s, abs=0.05)
    assert traj.path_length_m == pytest.approx(length_m, abs=0.05)
    # the three start within 0.2 m of each other at about (4.6, -1.8, 0.7)
    np.testing.assert_allclose(traj.positions_xyz[0], [4.6, -1.8, 0.7], atol=0.15)


def test_first_line_parsed_exactly(shared_data):
    traj = read_tum(shared_data / "euroc_gt" / "MH_01_easy.txt")
    assert traj.t_ns[0] == 1_403_636_580_838_560_000
    np.testing.assert_array_equal(traj.positions_xyz[0], [4.688319, -1.786938, 0.783338])


def _random_poses(n: int, seed: int = 0):
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    q = rng.normal(size=(n, 4))
    return rng.normal(size=(n, 3)) * 10, q / np.linalg.norm(q, axis=1, keepdims=True)


def test_write_then_read(tmp_path):
    pos, quat = _random_poses(50)
    t_s = 0.05 * np.arange(50) + 3.0
    path = tmp_path / "sub" / "traj.tum"
    write_tum(path, t_s, pos, quat)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#") and len(lines) == 51
    first = lines[1].split()
    assert len(first) == 8 and first[0] == "3.000000000"
    back = read_tum(path)
    np.testing.assert_array_equal(back.t_ns, np.round(t_s * 1e9).astype(np.int64))
    np.testing.assert_allclose(back.positions_xyz, pos, atol=5e-10)
    np.testing.assert_allclose(back.quats_xyzw, quat, atol=2e-9)
    assert [p.name for p in path.parent.iterdir()] == ["traj.tum"]  # no temp file left
    assert oct(os.stat(path).st_mode & 0o777) == "0o644"


def test_write_trajectory_keeps_nanoseconds(tmp_path):
    pos, quat = _random_poses(3)
    t_ns = 1_403_636_580_838_560_001 + np.array([0, 50_000_001, 100_000_002])
    write_trajectory_tum(tmp_path / "t.tum", Trajectory(t_ns, pos, quat))
    np.testing.assert_array_equal(read_tum(tmp_path / "t.tum").t_ns, t_ns)


def test_write_rejects_mismatched_lengths(tmp_path):
    pos, quat = _random_poses(3)
    with pytest.raises(ValueError, match="2 times, 3 positions"):
        write_tum(tmp_path / "x.tum", [0.0, 1.0], pos, quat)
    assert not (tmp_path / "x.tum").exists()


@pytest.mark.parametrize(
    "body, message",
    [
        ("1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n", r"line 3: expected 8 fields"),
        ("1.0 0 0 0 0 0 0 1\n2.0 0 0 zero 0 0 0 1\n", r"line 3: not a number"),
        ("1.0 0 0 0 0 0 0 1\n2.0 0 0 nan 0 0 0 1\n", r"pose 2 holds a non-finite"),
        ("# only a comment\n", r"holds no poses"),
    ],
)
def test_bad_files_name_file_and_line(tmp_path, body, message):
    path = tmp_path / "bad.txt"
    path.write_text("# t tx ty tz qx qy qz qw\n" + body)
    with pytest.raises(DatasetError, match=message) as err:
        read_tum(path)
    assert str(path) in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        read_tum(tmp_path / "nope.txt")
