"""Write any :class:`Sequence` as a EuRoC-style ROS1 or ROS2 bag that
:class:`~mrsim.data.rosbag.RosbagSequence` reads back (``rosbags``' own writers).

Topics are EuRoC's: ``/cam0/image_raw`` and ``/cam1/image_raw`` (``sensor_msgs/Image``, mono8),
``/imu0`` (``sensor_msgs/Imu``) and the ground truth as full poses on the Vicon topic
``/vicon/firefly_sbx/firefly_sbx`` (``geometry_msgs/TransformStamped``, the body pose). Header
stamps and record times are the sequence's timestamps. Like EuRoC's bags, the bag carries no
calibration: read it back with ``calibration:`` pointing at an ASL folder of the same sequence
(or rely on EuRoC's values).

The bag is built under a hidden folder beside ``out`` and moved into place at the end, so an
interrupted write never leaves a bag that looks complete.
"""

from __future__ import annotations

import heapq
import os
import shutil
from pathlib import Path

import numpy as np

from mrsim.data.types import Sequence
from mrsim.errors import ConfigError, DatasetError

CAM_TOPICS = ("/cam0/image_raw", "/cam1/image_raw")
IMU_TOPIC = "/imu0"
GROUND_TRUTH_TOPIC = "/vicon/firefly_sbx/firefly_sbx"
ROS_VERSIONS = (1, 2)
STORAGES = ("sqlite3", "mcap")


def write_bag(sequence: Sequence, out: str | os.PathLike, *, ros_version: int = 1,
              storage: str = "sqlite3", duration_s: float | None = None,
              overwrite: bool = False) -> Path:
    """Write ``sequence`` (its first ``duration_s`` seconds, or all) as a bag at ``out``: a
    ``.bag`` file for ROS1, a bag folder (``storage`` sqlite3 or mcap) for ROS2."""
    if ros_version not in ROS_VERSIONS:
        raise ConfigError(f"ros_version: {ros_version!r} is not allowed; allowed: 1, 2")
    if storage not in STORAGES:
        raise ConfigError(f"storage: {storage!r} is not allowed; allowed: sqlite3, mcap")
    if duration_s is not None and not duration_s > 0:
        raise ConfigError(f"duration_s must be > 0, got {duration_s}")
    out = Path(out)
    if out.exists() and not overwrite:
        raise DatasetError(f"{out} already exists")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        _write(sequence, tmp / out.name, ros_version, storage, duration_s)
        if out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()
        os.replace(tmp / out.name, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def _write(seq: Sequence, path: Path, ros_version: int, storage: str,
           duration_s: float | None) -> None:
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    t_end_ns = None if duration_s is None else int(seq.frame_t_ns[0]) + round(duration_s * 1e9)
    with _open_writer(path, ros_version, storage) as writer:
        messages = _Messages(typestore, ros_version)
        conns = {}
        streams = []
        cams = [0] + ([1] if seq.cam1 is not None else [])
        for cam in cams:
            conns[cam] = writer.add_connection(CAM_TOPICS[cam], "sensor_msgs/msg/Image",
                                               typestore=typestore)
        streams.append(_frames(seq, cams, t_end_ns))
        if seq.imu is not None:
            conns["imu"] = writer.add_connection(IMU_TOPIC, "sensor_msgs/msg/Imu",
                                                 typestore=typestore)
            streams.append(_timed(seq.imu.t_ns, "imu", t_end_ns))
        if getattr(seq, "has_ground_truth", True):
            conns["gt"] = writer.add_connection(
                GROUND_TRUTH_TOPIC, "geometry_msgs/msg/TransformStamped", typestore=typestore)
            streams.append(_timed(seq.ground_truth.t_ns, "gt", t_end_ns))
        for t_ns, _, kind, index in heapq.merge(*streams):
            if kind == "imu":
                data = messages.imu(seq.imu, index)
            elif kind == "gt":
                data = messages.pose(seq.ground_truth, index)
            else:
                data = messages.image(seq.image(index, kind), int(t_ns), kind)
            writer.write(conns[kind], int(t_ns), data)


def _open_writer(path: Path, ros_version: int, storage: str):
    if ros_version == 1:
        from rosbags.rosbag1 import Writer

        return Writer(path)
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    return Writer(path, version=9, storage_plugin=plugin)


def _frames(seq: Sequence, cams: list[int], t_end_ns: int | None):
    """(t_ns, order, cam, frame index) of every camera frame, in time order."""
    cam1_t_ns = getattr(seq, "cam1_t_ns", None)
    for index, t0 in enumerate(seq.frame_t_ns.tolist()):
        if t_end_ns is not None and t0 > t_end_ns:
            return
        yield (int(t0), 0, 0, index)
        if 1 in cams:
            t1 = int(cam1_t_ns[index]) if cam1_t_ns is not None else int(t0)
            if t1 >= 0:
                yield (t1, 1, 1, index)


def _timed(t_ns: np.ndarray, kind: str, t_end_ns: int | None):
    order = 2 if kind == "imu" else 3
    for index, t in enumerate(np.asarray(t_ns).tolist()):
        if t_end_ns is not None and t > t_end_ns:
            return
        yield (int(t), order, kind, index)


class _Messages:
    """Serialised EuRoC messages for one typestore (ROS1 or CDR)."""

    def __init__(self, typestore, ros_version: int):
        self.ts = typestore
        self.ros1 = ros_version == 1
        self._seq: dict[str, int] = {}
        T = typestore.types
        self.Header, self.Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
        self.Image, self.Imu = T["sensor_msgs/msg/Image"], T["sensor_msgs/msg/Imu"]
        self.Vector3 = T["geometry_msgs/msg/Vector3"]
        self.Quaternion = T["geometry_msgs/msg/Quaternion"]
        self.Transform = T["geometry_msgs/msg/Transform"]
        self.TransformStamped = T["geometry_msgs/msg/TransformStamped"]

    def _header(self, t_ns: int, frame_id: str):
        stamp = self.Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
        if self.ros1:
            seq = self._seq.get(frame_id, 0)
            self._seq[frame_id] = seq + 1
            return self.Header(seq=seq, stamp=stamp, frame_id=frame_id)
        return self.Header(stamp=stamp, frame_id=frame_id)

    def _bytes(self, msg, msgtype: str) -> bytes:
        if self.ros1:
            return self.ts.serialize_ros1(msg, msgtype)
        return self.ts.serialize_cdr(msg, msgtype)

    def image(self, grey: np.ndarray, t_ns: int, cam: int) -> bytes:
        grey = np.ascontiguousarray(grey, dtype=np.uint8)
        height, width = grey.shape
        msg = self.Image(header=self._header(t_ns, f"cam{cam}"), height=height, width=width,
                         encoding="mono8", is_bigendian=0, step=width, data=grey.reshape(-1))
        return self._bytes(msg, "sensor_msgs/msg/Image")

    def imu(self, imu, index: int) -> bytes:
        w, a = imu.gyro_rad_s[index], imu.accel_m_s2[index]
        no_orientation = np.zeros(9)
        no_orientation[0] = -1.0  # REP 145: orientation not estimated
        msg = self.Imu(
            header=self._header(int(imu.t_ns[index]), "imu4"),
            orientation=self.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=no_orientation,
            angular_velocity=self.Vector3(x=float(w[0]), y=float(w[1]), z=float(w[2])),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=self.Vector3(x=float(a[0]), y=float(a[1]), z=float(a[2])),
            linear_acceleration_covariance=np.zeros(9),
        )
        return self._bytes(msg, "sensor_msgs/msg/Imu")

    def pose(self, trajectory, index: int) -> bytes:
        p, q = trajectory.positions_xyz[index], trajectory.quats_xyzw[index]
        msg = self.TransformStamped(
            header=self._header(int(trajectory.t_ns[index]), "world"),
            child_frame_id="body",
            transform=self.Transform(
                translation=self.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=self.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                         w=float(q[3]))),
        )
        return self._bytes(msg, "geometry_msgs/msg/TransformStamped")
