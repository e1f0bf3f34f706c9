"""EuRoC-style rosbags in: ROS1 and ROS2 bags written with rosbags' writers read back exactly,
run exactly like the ASL folder of the same data, and bad bags fail in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from mrsim.cli import main
from mrsim.data.asl_writer import write_asl
from mrsim.data.euroc import EurocSequence
from mrsim.data.rosbag import RosbagSequence
from mrsim.data.rosbag_writer import write_bag
from mrsim.data.sources import open_source
from mrsim.errors import ConfigError, DatasetError
from tests.mrsim.data.test_asl_roundtrip import TinySequence

CLIP_S = 2.0
BAGS = {"ros1": ("MH_01.bag", 1, "sqlite3"), "ros2": ("MH_01_ros2", 2, "sqlite3"),
        "ros2-mcap": ("MH_01_mcap", 2, "mcap")}


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """2 s of the synthetic MH_01 as an ASL folder (no depth: stereo, as real data) and bags."""
    from mrsim.data.sources import synthetic_sequence

    root = tmp_path_factory.mktemp("bags")
    seq = synthetic_sequence("MH_01", duration_s=CLIP_S)
    asl = write_asl(seq, root / "MH_01_asl", depth=False, duration_s=CLIP_S)
    bags = {key: write_bag(seq, root / name, ros_version=version, storage=storage,
                           duration_s=CLIP_S) for key, (name, version, storage) in BAGS.items()}
    return asl, bags


@pytest.mark.parametrize("kind", sorted(BAGS))
def test_a_bag_reads_back_as_its_asl_folder(clip, kind):
    asl_path, bags = clip
    asl = EurocSequence(asl_path)
    bag = open_source(str(bags[kind]), calibration=asl_path)
    assert isinstance(bag, RosbagSequence) and bag.source == "euroc" and bag.name == "MH_01"
    assert bag.format == ("ROS1" if kind == "ros1" else "ROS2")
    assert np.array_equal(bag.frame_t_ns, asl.frame_t_ns) and len(bag.frame_t_ns) == 41
    assert np.array_equal(bag.stereo_frames(), asl.stereo_frames())
    assert bag.cam0 == asl.cam0 and bag.cam1 == asl.cam1
    for i in (0, 17, len(asl.frame_t_ns) - 1):
        for cam in (0, 1):
            assert np.array_equal(bag.image(i, cam), asl.image(i, cam))
    assert np.array_equal(bag.imu.t_ns, asl.imu.t_ns)
    assert np.array_equal(bag.imu.gyro_rad_s, asl.imu.gyro_rad_s)
    assert np.array_equal(bag.imu.accel_m_s2, asl.imu.accel_m_s2)
    assert bag.imu.rate_hz == asl.imu.rate_hz == 200.0
    gt, ref = bag.ground_truth, asl.ground_truth
    assert np.array_equal(gt.t_ns, ref.t_ns) and np.array_equal(gt.positions_xyz, ref.positions_xyz)
    assert np.array_equal(gt.quats_xyzw, ref.quats_xyzw)


def _scenario(tmp_path, name: str, robot: dict) -> str:
    sc = {"name": "clip", "descriptor": "brief256", "keyframes": {"rate_hz": 4},
          "robots": [{"name": "r1", **robot}]}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(sc))
    return str(path)


def _run_files(out) -> dict[str, str]:
    """Every file a run wrote, minus what names its source or measures wall time."""
    files = {}
    for p in sorted(out.rglob("*")):
        if p.is_file() and p.suffix in (".csv", ".tum", ".json") and p.name != "scenario.json":
            files[str(p.relative_to(out))] = p.read_text()
    summary = json.loads(files.pop("summary.json"))
    for key in ("wall_s", "dataset_origins", "config_hash"):
        summary.pop(key)
    for robot in summary["robots"]:
        robot.pop("source")
    files["summary.json"] = summary
    return files


def test_a_run_on_bags_matches_the_run_on_the_asl_folder(clip, tmp_path):
    asl, bags = clip
    outs = {}
    for kind, robot in [("asl", {"source": str(asl)})] + [
            (k, {"source": str(bags[k]), "calibration": str(asl)}) for k in ("ros1", "ros2")]:
        outs[kind] = tmp_path / kind
        rc = main(["run", _scenario(tmp_path, kind, robot), "--out", str(outs[kind]), "--quiet",
                   "--workers", "1"])
        assert rc == 0
    ref = _run_files(outs["asl"])
    assert ref["summary.json"]["robots"][0]["keyframes"] >= 8
    assert ref["summary.json"]["robots"][0]["uplink_bytes"] > 0
    for kind in ("ros1", "ros2"):
        got = _run_files(outs[kind])
        assert got.keys() == ref.keys()
        for name in ref:
            assert got[name] == ref[name], f"{kind}: {name} differs from the ASL run"


def test_data_info_describes_a_bag_and_its_calibration(clip, capsys):
    asl, bags = clip
    assert main(["data", "info", str(bags["ros1"])]) == 0
    out = capsys.readouterr().out
    assert "rosbag        ROS1, " in out
    assert "cam0          /cam0/image_raw (sensor_msgs/Image, 41 messages)" in out
    assert "ground_truth  /vicon/firefly_sbx/firefly_sbx (geometry_msgs/TransformStamped" in out
    assert "calibration   EuRoC VI-sensor defaults" in out
    assert "frames        cam0 41, stereo pairs 41" in out
    assert main(["data", "info", str(bags["ros2"]), "--calibration", str(asl)]) == 0
    out = capsys.readouterr().out
    assert f"calibration   {asl} (sensor.yaml files)" in out and "rosbag        ROS2" in out


def test_euroc_default_calibration_is_that_of_real_euroc(shared_data):
    """The defaults are EuRoC's own sensor.yaml (compared with the real V1_01 files)."""
    from mrsim.data.euroc_calibration import euroc_defaults, read_calibration

    real = read_calibration(shared_data / "euroc_v101_micro")
    ours = euroc_defaults()
    assert ours.cam0 == real.cam0 and ours.cam1 == real.cam1
    imu = EurocSequence(shared_data / "euroc_v101_micro").imu
    assert imu.gyro_noise_density == 1.6968e-4 and imu.accel_random_walk == 3.0e-3
    assert real.imu["rate_hz"] == 200.0


# -- small bags and bad input -------------------------------------------------------------------


def _tiny_bag(tmp_path, ros_version: int = 1, **kwargs):
    seq = TinySequence(n_frames=5, **kwargs)
    name = "tiny.bag" if ros_version == 1 else "tiny_ros2"
    return seq, write_bag(seq, tmp_path / name, ros_version=ros_version), write_asl(
        seq, tmp_path / "tiny_asl", depth=False)


def test_a_bag_without_the_expected_topics_lists_the_topics_it_has(tmp_path, capsys):
    _, bag, asl = _tiny_bag(tmp_path)
    rc = main(["data", "info", str(bag), "--calibration", str(asl), "--topic",
               "cam0=/camera/left"])
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert "no cam0 topic /camera/left" in err
    assert ("the bag has: /cam0/image_raw (sensor_msgs/Image, 5), /cam1/image_raw "
            "(sensor_msgs/Image, 5), /imu0 (sensor_msgs/Imu, 50), "
            "/vicon/firefly_sbx/firefly_sbx (geometry_msgs/TransformStamped, 43)") in err
    with pytest.raises(DatasetError, match="imu topic /imu1 .* the bag has: /cam0"):
        RosbagSequence(bag, calibration=asl, topics={"imu": "/imu1"})
    with pytest.raises(DatasetError, match="cam1 topic /imu0 is sensor_msgs/msg/Imu, expected"):
        RosbagSequence(bag, calibration=asl, topics={"cam1": "/imu0"})
    with pytest.raises(ConfigError, match="unknown topic role 'camera0'.*did you mean 'cam0'"):
        RosbagSequence(bag, calibration=asl, topics={"camera0": "/cam0/image_raw"})


def test_topics_left_at_their_defaults_may_be_missing(tmp_path):
    seq, bag, asl = _tiny_bag(tmp_path)
    # a stream named in the scenario is read from that topic
    renamed = RosbagSequence(bag, calibration=asl, topics={"cam0": "/cam1/image_raw"})
    assert np.array_equal(renamed.image(2, 0), seq.image(2, 1))
    # the defaults that are gone leave no stream
    seq.cam1 = None
    seq.imu = None
    mono_bag = write_bag(seq, tmp_path / "mono.bag")
    got = RosbagSequence(mono_bag, calibration=asl)
    assert got.cam1 is None and got.imu is None and got.topics.keys() == {"cam0", "ground_truth"}
    assert np.array_equal(got.image(3), seq.image(3))
    assert got.ground_truth_origin.startswith("topic /vicon/firefly_sbx/firefly_sbx")


def test_calibration_must_fit_the_images(tmp_path):
    _, bag, asl = _tiny_bag(tmp_path)
    with pytest.raises(DatasetError, match=r"cam0 images are 40x30, but the calibration "
                                           r"\(EuRoC VI-sensor defaults\) says 752x480"):
        RosbagSequence(bag)
    with pytest.raises(DatasetError, match="has no cam0/sensor.yaml"):
        RosbagSequence(bag, calibration=tmp_path)


def _write_leica_bag(path, seq: TinySequence):
    """A bag with Leica-style ground truth: positions only (geometry_msgs/PointStamped)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    from mrsim.data.rosbag_writer import _Messages

    ts = get_typestore(Stores.ROS1_NOETIC)
    m = _Messages(ts, 1)
    T = ts.types
    with Writer(path) as w:
        cam = w.add_connection("/cam0/image_raw", "sensor_msgs/msg/Image", typestore=ts)
        leica = w.add_connection("/leica/position", "geometry_msgs/msg/PointStamped",
                                 typestore=ts)
        for i, t in enumerate(seq.frame_t_ns.tolist()):
            w.write(cam, t, m.image(seq.image(i), t, 0))
        for t, p in zip(seq.ground_truth.t_ns.tolist(), seq.ground_truth.positions_xyz):
            msg = T["geometry_msgs/msg/PointStamped"](
                header=m._header(t, "leica"), point=T["geometry_msgs/msg/Point"](*map(float, p)))
            w.write(leica, t, ts.serialize_ros1(msg, "geometry_msgs/msg/PointStamped"))


def test_leica_positions_are_described_and_a_ground_truth_file_is_asked_for(tmp_path, capsys):
    seq, _, asl = _tiny_bag(tmp_path)
    bag = tmp_path / "leica.bag"
    _write_leica_bag(bag, seq)
    got = RosbagSequence(bag, calibration=asl)
    assert not got.has_ground_truth and got.topics["ground_truth"] == "/leica/position"
    with pytest.raises(DatasetError, match="carries positions only .* give a ground_truth: file"):
        got.frames_with_ground_truth()
    assert main(["data", "info", str(bag), "--calibration", str(asl)]) == 0
    out = capsys.readouterr().out
    assert "gt positions  43 points over 0.210 s" in out and "/leica/position" in out
    csv = asl / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    with_file = RosbagSequence(bag, calibration=asl, ground_truth=csv)
    assert with_file.has_ground_truth and with_file.ground_truth_origin == str(csv)
    assert np.array_equal(with_file.ground_truth.positions_xyz, seq.ground_truth.positions_xyz)


def test_scenario_fields_for_bags_are_checked(tmp_path):
    from mrsim.config.scenario import scenario_from_dict as load_scenario

    base = {"name": "b", "robots": [{"name": "r1", "source": "synthetic:MH_01"}]}
    plain = load_scenario(base).config_hash()
    same = load_scenario({**base, "robots": [{**base["robots"][0], "topics": {}}]})
    assert same.config_hash() == plain  # the new fields leave old scenarios' ids alone
    with pytest.raises(ConfigError, match=r"unknown key 'robots\[0\]\.topics\.cam2'.*'cam1'"):
        load_scenario({**base, "robots": [{"name": "r1", "topics": {"cam2": "/x"}}]})
    with pytest.raises(ConfigError, match="calibration apply to rosbag sources only"):
        open_source("synthetic:MH_01", calibration=str(tmp_path))


def test_a_missing_bag_is_named(tmp_path, capsys):
    rc = main(["data", "info", str(tmp_path / "nothere.bag")])
    err = capsys.readouterr().err
    assert rc == 1 and "rosbag" in err and "nothere.bag does not exist" in err
    (tmp_path / "broken.bag").write_bytes(b"not a bag at all")
    rc = main(["data", "info", str(tmp_path / "broken.bag")])
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith("mrsim: error: cannot read rosbag") and err.count("\n") == 1


# -- real EuRoC data in a bag ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def micro_bag(shared_data, tmp_path_factory):
    """The real V1_01 micro ASL folder (4.7 s, distorted stereo, 200 Hz IMU) as a ROS1 bag."""
    asl = shared_data / "euroc_v101_micro"
    bag = write_bag(EurocSequence(asl), tmp_path_factory.mktemp("micro") / "V1_01_easy.bag")
    return asl, bag, shared_data / "euroc_gt" / "V1_01_easy_original.txt"


def test_a_real_euroc_bag_reads_back_with_euroc_default_calibration(micro_bag):
    asl_path, bag_path, gt = micro_bag
    asl = EurocSequence(asl_path, ground_truth=gt)
    bag = RosbagSequence(bag_path, ground_truth=gt)  # no calibration: EuRoC's values
    assert bag.name == "V1_01" and bag.calibration == "EuRoC VI-sensor defaults"
    assert bag.cam0 == asl.cam0 and bag.cam1 == asl.cam1
    assert np.array_equal(bag.frame_t_ns, asl.frame_t_ns)
    assert np.array_equal(bag.cam1_t_ns, asl.cam1_t_ns)  # cam1's rows without a PNG stay out
    for i in (0, 50, len(asl.frame_t_ns) - 1):
        assert np.array_equal(bag.image(i, 0), asl.image(i, 0))
        assert np.array_equal(bag.image(i, 1), asl.image(i, 1))
    assert np.array_equal(bag.imu.accel_m_s2, asl.imu.accel_m_s2)
    assert not bag.topics.keys() & {"ground_truth"}  # the ASL folder has none: neither has the bag
    assert np.array_equal(bag.frames_with_ground_truth(), asl.frames_with_ground_truth())


@pytest.mark.slow
def test_a_run_on_a_real_euroc_bag_matches_the_asl_run(micro_bag, tmp_path):
    asl, bag, gt = micro_bag
    outs = {}
    for kind, source in (("asl", asl), ("bag", bag)):
        outs[kind] = tmp_path / kind
        path = _scenario(tmp_path, kind, {"source": str(source), "ground_truth": str(gt)})
        assert main(["run", path, "--out", str(outs[kind]), "--quiet", "--workers", "1"]) == 0
    ref, got = _run_files(outs["asl"]), _run_files(outs["bag"])
    assert ref["summary.json"]["robots"][0]["keyframes"] >= 12
    assert ref["summary.json"]["robots"][0].pop("sequence") == "euroc_v101_micro"  # folder name
    assert got["summary.json"]["robots"][0].pop("sequence") == "V1_01"  # from V1_01_easy.bag
    assert got == ref
