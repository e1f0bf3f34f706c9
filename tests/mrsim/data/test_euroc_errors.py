"""Bad input to the EuRoC loader: every error names the file (and line) and what is wrong."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mrsim.data.euroc import EurocSequence, read_ground_truth, sequence_name
from mrsim.data.sources import open_source
from mrsim.errors import ConfigError, DatasetError
from tests.mrsim.data.test_asl_roundtrip import TinySequence, install_fake_synth, write_tiny


@pytest.fixture
def tiny(tmp_path):
    return write_tiny(tmp_path / "MH_02_easy")[1]


def _replace_line(path, line_no: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[line_no - 1] = text
    path.write_text("\n".join(lines) + "\n")


def test_missing_folder(tmp_path):
    with pytest.raises(DatasetError, match=r"dataset folder .*nope does not exist"):
        EurocSequence(tmp_path / "nope")


def test_folder_without_mav0(tmp_path):
    with pytest.raises(DatasetError, match=r"not an EuRoC ASL folder: missing mav0/"):
        EurocSequence(tmp_path)


def test_mav0_without_cam0_files(tiny):
    (tiny / "mav0" / "cam0" / "sensor.yaml").unlink()
    with pytest.raises(DatasetError, match=r"missing mav0/cam0/sensor.yaml$"):
        EurocSequence(tiny)


def test_a_file_is_not_a_folder(tmp_path):
    (tmp_path / "f.zip").write_bytes(b"PK")
    with pytest.raises(DatasetError, match="is not a folder"):
        EurocSequence(tmp_path / "f.zip")


def test_bad_csv_value_names_file_and_line(tiny):
    csv = tiny / "mav0" / "imu0" / "data.csv"
    _replace_line(csv, 5, "1403715273282142976,0.1,0.2,x,0.4,0.5,0.6")
    with pytest.raises(DatasetError, match=r"imu0/data.csv, line 5: not a number"):
        EurocSequence(tiny)


def test_short_csv_row_names_file_and_line(tiny):
    csv = tiny / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    _replace_line(csv, 3, "1403715273317142976,1.0,2.0")
    expected = r"state_groundtruth_estimate0/data.csv, line 3: 2 values"
    with pytest.raises(DatasetError, match=expected):
        EurocSequence(tiny)


def test_bad_timestamp_and_order(tiny):
    csv = tiny / "mav0" / "cam0" / "data.csv"
    lines = csv.read_text().splitlines()
    _replace_line(csv, 3, "1.5e18," + lines[2].split(",")[1])
    with pytest.raises(DatasetError, match=r"cam0/data.csv, line 3: timestamp '1.5e18'"):
        EurocSequence(tiny)
    lines[2], lines[3] = lines[3], lines[2]
    csv.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match=r"cam0/data.csv, line 4: timestamp does not increase"):
        EurocSequence(tiny)


def test_invalid_yaml_names_file_and_line(tiny):
    path = tiny / "mav0" / "cam1" / "sensor.yaml"
    text = path.read_text().replace("resolution: [40, 30]", "resolution: [40, 30")
    path.write_text(text)
    line_no = text.splitlines().index("resolution: [40, 30") + 1
    # PyYAML notices the missing bracket on the broken line or the next one
    expected = rf"cam1/sensor.yaml, line ({line_no}|{line_no + 1}): invalid YAML"
    with pytest.raises(DatasetError, match=expected):
        EurocSequence(tiny)


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("intrinsics:", "intrinsic:", r"cam0/sensor.yaml: missing field 'intrinsics'"),
        ("resolution: [40, 30]", "resolution: [40]",
         r"field 'resolution' has 1 values, expected 2"),
        ("camera_model: pinhole", "camera_model: omni", r"camera_model 'omni' is not supported"),
        ("distortion_model: radial-tangential", "distortion_model: equidistant",
         r"distortion_model 'equidistant' is not supported \(allowed: none, plumb_bob, "),
        ("  cols: 4", "  cols: 3", r"field 'T_BS' is 4x3, expected 4x4"),
    ],
)
def test_bad_camera_fields(tiny, old, new, message):
    path = tiny / "mav0" / "cam0" / "sensor.yaml"
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(DatasetError, match=message):
        EurocSequence(tiny)


def test_unreadable_png_names_the_file(tiny):
    seq = EurocSequence(tiny)
    seq.image_path(2, 0).write_bytes(b"not a png")
    expected = r"cannot read image .*cam0/data/\d+\.png \(unreadable\)"
    with pytest.raises(DatasetError, match=expected):
        seq.image(2, 0)
    seq.image(1, 0)  # the others still load


def test_image_of_wrong_size(tiny):
    seq = EurocSequence(tiny)
    shutil.copyfile(seq.image_path(0, 0), seq.image_path(0, 1))
    (tiny / "mav0" / "cam1" / "sensor.yaml").write_text(
        (tiny / "mav0" / "cam1" / "sensor.yaml").read_text().replace("[40, 30]", "[41, 30]"))
    with pytest.raises(DatasetError, match=r"is 40x30, but sensor.yaml says 41x30"):
        EurocSequence(tiny).image(0, 1)


def test_cam1_rows_without_png_are_dropped_and_unpaired(tiny):
    seq = EurocSequence(tiny)
    seq.image_path(1, 1).unlink()
    seq = EurocSequence(tiny)
    assert seq.dropped_rows == {"cam0": 0, "cam1": 1}
    np.testing.assert_array_equal(seq.stereo_frames(), [0, 2, 3])
    assert seq.cam1_t_ns[1] == -1
    with pytest.raises(DatasetError, match=r"cam0 frame 1 \(t=\d+ ns\) has no cam1 frame"):
        seq.image(1, 1)


def test_ground_truth_folder_gt0_and_explicit_file(tiny, tmp_path):
    mav0 = tiny / "mav0"
    expected = EurocSequence(tiny).ground_truth
    (mav0 / "state_groundtruth_estimate0").rename(mav0 / "gt0")
    seq = EurocSequence(tiny)
    assert seq.ground_truth_path == mav0 / "gt0" / "data.csv"
    np.testing.assert_array_equal(seq.ground_truth.positions_xyz, expected.positions_xyz)
    moved = tmp_path / "elsewhere.csv"
    (mav0 / "gt0" / "data.csv").rename(moved)
    assert not EurocSequence(tiny).has_ground_truth
    np.testing.assert_array_equal(
        EurocSequence(tiny, ground_truth=moved).ground_truth.t_ns, expected.t_ns)
    with pytest.raises(DatasetError, match="ground-truth file .*missing.txt does not exist"):
        EurocSequence(tiny, ground_truth=tmp_path / "missing.txt")
    with pytest.raises(DatasetError, match="does not exist"):
        read_ground_truth(tmp_path / "missing.txt")


def test_ground_truth_sensor_offset_gives_body_poses(tiny):
    gt_dir = tiny / "mav0" / "state_groundtruth_estimate0"
    expected = EurocSequence(tiny).ground_truth
    yaml = gt_dir / "sensor.yaml"
    # the tracked marker sits 0.5 m along the body's x axis: T_B_S translation (0.5, 0, 0)
    first_row, moved_row = "data: [1.0, 0.0, 0.0, 0.0,", "data: [1.0, 0.0, 0.0, 0.5,"
    yaml.write_text(yaml.read_text().replace(first_row, moved_row))
    T_W_S = expected.poses_at(expected.t_ns)  # rewrite the CSV: these are now marker poses
    lines = ["#t,p,q"]
    for t, T, q in zip(expected.t_ns, T_W_S, expected.quats_xyzw, strict=True):
        p = T[:3, 3]
        lines.append(f"{t}," + ",".join(repr(float(v)) for v in (*p, q[3], q[0], q[1], q[2])))
    (gt_dir / "data.csv").write_text("\n".join(lines) + "\n")
    body = EurocSequence(tiny).ground_truth
    offset = np.array([0.5, 0.0, 0.0])
    np.testing.assert_allclose(body.positions_xyz,
                               T_W_S[:, :3, 3] - np.einsum("nij,j->ni", T_W_S[:, :3, :3], offset),
                               atol=1e-12)
    assert body.velocities_m_s is None


def test_name_from_folder(tmp_path):
    assert sequence_name(tmp_path / "MH_01_easy") == "MH_01"
    assert sequence_name(tmp_path / "V2_03_difficult" / "mav0") == "V2_03"
    assert sequence_name(tmp_path / "my_run") == "my_run"


def test_open_source_paths_and_errors(tiny, tmp_path):
    seq = open_source("MH_02_easy", base_dir=tiny.parent)
    assert isinstance(seq, EurocSequence) and seq.name == "MH_02"
    assert open_source(f"euroc:{tiny}").name == "MH_02"
    with pytest.raises(DatasetError, match=r"dataset folder .*absent does not exist"):
        open_source("absent", base_dir=tmp_path)
    expected = r"unknown dataset source kind 'synth'.*did you mean 'synthetic'"
    with pytest.raises(ConfigError, match=expected):
        open_source("synth:MH_01")
    with pytest.raises(ConfigError, match="ground_truth applies to ASL folders only"):
        open_source("synthetic:MH_01", ground_truth="x.txt")


def test_open_source_synthetic_names(monkeypatch):
    install_fake_synth(monkeypatch)
    assert isinstance(open_source("synthetic:MH_02", seed=3), TinySequence)
    expected = (r"unknown synthetic sequence 'MH_1' \(did you mean 'MH_01'\?\) "
                r"\(known: MH_01, MH_02, MH_03\)")
    with pytest.raises(ConfigError, match=expected):
        open_source("synthetic:MH_1")
