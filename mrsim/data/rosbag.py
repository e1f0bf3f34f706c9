"""EuRoC-style ROS1 and ROS2 bags as a :class:`Sequence` (the ``rosbags`` library, pure Python).

A ROS1 bag is one ``.bag`` file; a ROS2 bag is a folder with ``metadata.yaml`` (sqlite3 or
mcap storage; its ``.db3``/``.mcap`` file may be named instead). Topics, with EuRoC's names
by default (see :data:`DEFAULT_TOPICS`):

- ``cam0``, ``cam1``: ``sensor_msgs/Image`` (mono8, or colour turned grey) or
  ``sensor_msgs/CompressedImage``; cam1 frames are paired with cam0 frames by stamp (1 ms);
- ``imu``: ``sensor_msgs/Imu``;
- ``ground_truth``: a pose topic (``geometry_msgs/TransformStamped``, ``PoseStamped``,
  ``PoseWithCovarianceStamped`` or ``nav_msgs/Odometry``), or Leica's ``PointStamped``, which
  carries positions only: runs then need a ``ground_truth:`` file (a TUM or EuRoC CSV file,
  which replaces the topic whenever it is given).

Timestamps are the messages' header stamps (as in EuRoC's ASL ``data.csv``), or the bag's
record time where a stamp is zero. A role left at its default may be missing from the bag
(cam1, IMU, ground truth; cam0 never); a topic named in the scenario must be there. A missing
topic is one error line that lists the topics the bag has.

Bags carry no calibration: it comes from a ``calibration:`` folder of ``sensor.yaml`` files or
EuRoC's VI-sensor values (:mod:`mrsim.data.euroc_calibration`). The bag is read once when
opened (stamps, IMU, ground truth); images are read again, one message at a time, when asked for.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mrsim.data.types import ImuData, Sequence, Trajectory
from mrsim.errors import ConfigError, DatasetError, allowed_list, did_you_mean

DEFAULT_TOPICS: dict[str, str | tuple[str, ...]] = {
    "cam0": "/cam0/image_raw",
    "cam1": "/cam1/image_raw",
    "imu": "/imu0",
    "ground_truth": ("/leica/position", "/vicon/firefly_sbx/firefly_sbx"),  # first one present
}
ROLES = tuple(DEFAULT_TOPICS)
IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
IMU_TYPES = ("sensor_msgs/msg/Imu",)
POSE_TYPES = ("geometry_msgs/msg/TransformStamped", "geometry_msgs/msg/PoseStamped",
              "geometry_msgs/msg/PoseWithCovarianceStamped", "nav_msgs/msg/Odometry")
POSITION_TYPES = ("geometry_msgs/msg/PointStamped",)
_ROLE_TYPES = {"cam0": IMAGE_TYPES, "cam1": IMAGE_TYPES, "imu": IMU_TYPES,
               "ground_truth": POSE_TYPES + POSITION_TYPES}
_GREY = {"mono8": None, "8UC1": None, "rgb8": "COLOR_RGB2GRAY", "bgr8": "COLOR_BGR2GRAY",
         "rgba8": "COLOR_RGBA2GRAY", "bgra8": "COLOR_BGRA2GRAY"}
_CHANNELS = {"mono8": 1, "8UC1": 1, "rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4}


def bag_path(path: str | os.PathLike) -> Path | None:
    """The bag at ``path`` (a ``.bag`` file, a ROS2 bag folder or the storage file inside
    one), or None when ``path`` is no bag."""
    path = Path(path)
    if path.is_file():
        if path.suffix == ".bag":
            return path
        if path.suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").is_file():
            return path.parent
        return None
    if path.is_dir() and (path / "metadata.yaml").is_file():
        return path
    return None


def check_topics(topics: Mapping[str, str | None] | None) -> dict[str, str]:
    """The topic names a scenario set, by role; an unknown role is named with the allowed."""
    out = {}
    for role, name in (topics or {}).items():
        if role not in ROLES:
            raise ConfigError(f"unknown topic role '{role}'{did_you_mean(role, ROLES)}; "
                              f"allowed: {allowed_list(ROLES)}")
        if name is not None:
            if not str(name).strip():
                raise ConfigError(f"topics.{role}: an empty topic name")
            out[role] = str(name).strip()
    return out


def _stamp_ns(header, log_t_ns: int) -> int:
    stamp = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return stamp if stamp > 0 else int(log_t_ns)


def _pose_of(msg, msgtype: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(position xyz, quaternion xyzw) of a pose message."""
    if msgtype == "geometry_msgs/msg/TransformStamped":
        p, q = msg.transform.translation, msg.transform.rotation
    elif msgtype == "geometry_msgs/msg/PoseStamped":
        p, q = msg.pose.position, msg.pose.orientation
    else:  # PoseWithCovarianceStamped, Odometry: pose.pose
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)


class RosbagSequence(Sequence):
    """A EuRoC-style ROS1/ROS2 bag (see the module docstring); images load lazily.

    ``topics`` maps roles (cam0, cam1, imu, ground_truth) to topic names (defaults: EuRoC's);
    ``calibration`` names a ``sensor.yaml`` folder (default: EuRoC's values);
    ``ground_truth`` a TUM or EuRoC-CSV file that replaces the ground-truth topic.
    """

    source = "euroc"
    dropped_reason = "messages with a repeated stamp"

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        topics: Mapping[str, str | None] | None = None,
        calibration: str | os.PathLike | None = None,
        ground_truth: str | os.PathLike | None = None,
        name: str | None = None,
    ):
        found = bag_path(path)
        if found is None:
            raise DatasetError(f"{path} is not a rosbag (expected a .bag file or a ROS2 bag "
                               "folder with metadata.yaml)")
        self.bag = found
        self.origin = str(path)
        self.name = name or _sequence_name(found)
        self._explicit = check_topics(topics)
        self._reader = None
        reader = self._open_reader()
        try:
            self.format = "ROS2" if reader.is2 else "ROS1"
            self.bag_topics = {t: (info.msgtype, info.msgcount)
                               for t, info in sorted(reader.topics.items())}
            self.topics = self._choose_topics()
            self._read_streams(reader)
        finally:
            reader.close()
        self._set_calibration(calibration)
        self._set_ground_truth(ground_truth)

    # -- opening -------------------------------------------------------------------------------

    def _open_reader(self):
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore

        try:
            reader = AnyReader([self.bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
            reader.open()
        except (AnyReaderError, OSError) as exc:
            detail = " ".join(str(exc).split()) or type(exc).__name__
            raise DatasetError(f"cannot read rosbag {self.bag}: {detail}") from None
        return reader

    def _topic_list(self) -> str:
        if not self.bag_topics:
            return "none"
        return ", ".join(f"{t} ({(mt or '?').replace('/msg/', '/')}, {n})"
                         for t, (mt, n) in self.bag_topics.items())

    def _choose_topics(self) -> dict[str, str]:
        """Role -> topic present in the bag (roles without a topic are left out)."""
        chosen = {}
        for role in ROLES:
            if role in self._explicit:
                candidates, explicit = (self._explicit[role],), True
            else:
                default = DEFAULT_TOPICS[role]
                candidates = default if isinstance(default, tuple) else (default,)
                explicit = role == "cam0"
            taken = [r for r in self._explicit if r != role and self._explicit[r] in candidates]
            if taken and explicit:
                raise ConfigError(f"topics.{role} and topics.{taken[0]} both name "
                                  f"{candidates[0]}; each stream needs its own topic")
            topic = next((t for t in candidates if t in self.bag_topics and not taken), None)
            if topic is None:
                if explicit:
                    raise DatasetError(
                        f"rosbag {self.bag}: no {role} topic {' or '.join(candidates)} "
                        f"(name it with topics.{role}); the bag has: {self._topic_list()}")
                continue
            msgtype = self.bag_topics[topic][0]
            if msgtype not in _ROLE_TYPES[role]:
                short = ", ".join(t.replace("/msg/", "/") for t in _ROLE_TYPES[role])
                raise DatasetError(f"rosbag {self.bag}: {role} topic {topic} is {msgtype}, "
                                   f"expected one of {short}")
            chosen[role] = topic
        return chosen

    def _read_streams(self, reader) -> None:
        """One pass over the bag: image stamps (and where to find each), IMU, ground truth."""
        by_topic = {c.topic: c for c in reader.connections if c.topic in self.topics.values()}
        role_of = {t: r for r, t in self.topics.items()}
        images: dict[str, list] = {"cam0": [], "cam1": []}
        imu, truth, sizes = [], [], {}
        for connection, log_t_ns, raw in reader.messages(connections=list(by_topic.values())):
            role = role_of[connection.topic]
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = _stamp_ns(msg.header, log_t_ns)
            if role in images:
                images[role].append((stamp, int(log_t_ns)))
                if connection.msgtype == IMAGE_TYPES[0]:
                    sizes.setdefault(role, (int(msg.width), int(msg.height)))
            elif role == "imu":
                w, a = msg.angular_velocity, msg.linear_acceleration
                imu.append((stamp, w.x, w.y, w.z, a.x, a.y, a.z))
            else:
                truth.append((stamp, connection.msgtype, msg))
        self.image_sizes = sizes
        self.dropped_rows = {}
        self._frames = {}
        for role, rows in images.items():
            if role not in self.topics:
                continue
            stamps, log_t = self._unique_sorted(role, rows)
            if role == "cam0" and len(stamps) == 0:
                raise DatasetError(f"rosbag {self.bag}: cam0 topic {self.topics['cam0']} holds "
                                   "no messages")
            self._frames[role] = (stamps, log_t)
        self.frame_t_ns = self._frames["cam0"][0]
        imu.sort(key=lambda r: r[0])
        self._imu_t_ns = np.array([r[0] for r in imu], dtype=np.int64)
        self._imu_rows = np.array([r[1:] for r in imu], dtype=np.float64).reshape(-1, 6)
        self._truth = truth

    def _unique_sorted(self, role: str, rows: list) -> tuple[np.ndarray, list[int]]:
        """Frames by stamp; a repeated stamp keeps its first message (the rest are counted)."""
        rows = sorted(rows, key=lambda r: r[0])
        keep = [r for i, r in enumerate(rows) if i == 0 or r[0] != rows[i - 1][0]]
        if len(keep) != len(rows):
            self.dropped_rows[role] = len(rows) - len(keep)
        return (np.array([r[0] for r in keep], dtype=np.int64), [r[1] for r in keep])

    def _set_calibration(self, calibration) -> None:
        from mrsim.data.euroc import STEREO_TOLERANCE_NS, _pair_by_timestamp
        from mrsim.data.euroc_calibration import euroc_defaults, read_calibration

        with_cam1 = "cam1" in self.topics
        calib = (read_calibration(calibration, with_cam1=with_cam1) if calibration is not None
                 else euroc_defaults())
        self.calibration = calib.origin
        self.cam0 = calib.cam0
        self.cam1 = calib.cam1 if with_cam1 else None
        for role, cam in (("cam0", self.cam0), ("cam1", self.cam1)):
            size = self.image_sizes.get(role)
            if cam is not None and size is not None and size != (cam.width_px, cam.height_px):
                raise DatasetError(
                    f"rosbag {self.bag}: {role} images are {size[0]}x{size[1]}, but the "
                    f"calibration ({calib.origin}) says {cam.width_px}x{cam.height_px}")
        self._T_B_tracker = calib.T_B_tracker
        self._cam1_index = np.full(len(self.frame_t_ns), -1, dtype=np.int64)
        if self.cam1 is not None:
            self._cam1_index = _pair_by_timestamp(self.frame_t_ns, self._frames["cam1"][0],
                                                  STEREO_TOLERANCE_NS)
        self.imu = None
        if "imu" in self.topics:
            rows = self._imu_rows
            self.imu = ImuData(t_ns=self._imu_t_ns, gyro_rad_s=rows[:, 0:3],
                               accel_m_s2=rows[:, 3:6], **calib.imu)
        self._imu_rows = self._imu_t_ns = None

    def _set_ground_truth(self, ground_truth) -> None:
        self.ground_truth_path = Path(ground_truth) if ground_truth is not None else None
        self.ground_truth_positions = None
        self._ground_truth = None
        truth, self._truth = self._truth, None
        if self.ground_truth_path is not None:
            from mrsim.data.euroc import read_ground_truth

            self._ground_truth = read_ground_truth(self.ground_truth_path)
            return
        if not truth:
            return
        truth.sort(key=lambda r: r[0])
        t_ns = np.array([r[0] for r in truth], dtype=np.int64)
        msgtype = truth[0][1]
        if msgtype in POSITION_TYPES:
            self.ground_truth_positions = (
                t_ns, np.array([(m.point.x, m.point.y, m.point.z) for _, _, m in truth]))
            return
        poses = [_pose_of(m, mt) for _, mt, m in truth]
        trajectory = Trajectory(t_ns, [p for p, _ in poses], [q for _, q in poses])
        if self._T_B_tracker is not None and not np.allclose(self._T_B_tracker, np.eye(4)):
            from mrsim.data.euroc import _to_body_frame

            trajectory = _to_body_frame(trajectory, self._T_B_tracker)
        self._ground_truth = trajectory

    # -- ground truth ----------------------------------------------------------------------------

    @property
    def has_ground_truth(self) -> bool:
        return self._ground_truth is not None

    @property
    def ground_truth(self) -> Trajectory:  # type: ignore[override]
        if self._ground_truth is not None:
            return self._ground_truth
        if self.ground_truth_positions is not None:
            raise DatasetError(
                f"rosbag {self.bag}: ground-truth topic {self.topics['ground_truth']} carries "
                "positions only (geometry_msgs/PointStamped): give a ground_truth: file with "
                "orientations (TUM, or EuRoC's state_groundtruth_estimate0/data.csv)")
        raise DatasetError(
            f"rosbag {self.bag} has no ground truth: no topic "
            f"{' or '.join(DEFAULT_TOPICS['ground_truth'])} (name one with topics.ground_truth) "
            "and no ground_truth: file")

    @property
    def ground_truth_origin(self) -> str | None:
        if self.ground_truth_path is not None:
            return str(self.ground_truth_path)
        if self._ground_truth is None:
            return None
        how = ("its T_BS from the calibration's vicon0/sensor.yaml applied"
               if self._T_B_tracker is not None else "taken as the body pose")
        return f"topic {self.topics['ground_truth']}, {how}"

    # -- images --------------------------------------------------------------------------------

    @property
    def cam1_t_ns(self) -> np.ndarray:
        """Per cam0 frame, the paired cam1 stamp, or -1 where cam1 has no frame."""
        if self.cam1 is None:
            return self._cam1_index.copy()
        return np.where(self._cam1_index >= 0, self._frames["cam1"][0][self._cam1_index], -1)

    def stereo_frames(self) -> np.ndarray:
        return np.flatnonzero(self._cam1_index >= 0)

    def image(self, index: int, cam: int = 0) -> np.ndarray:
        if cam not in (0, 1):
            raise ValueError(f"cam must be 0 or 1, got {cam}")
        role = f"cam{cam}"
        if cam == 1:
            if self.cam1 is None:
                raise DatasetError(f"rosbag {self.bag} has no cam1")
            j = int(self._cam1_index[index])
            if j < 0:
                raise DatasetError(f"rosbag {self.bag}: cam0 frame {index} (t="
                                   f"{int(self.frame_t_ns[index])} ns) has no cam1 frame "
                                   "within 1 ms")
        else:
            j = int(index)
        stamps, log_t = self._frames[role]
        msg, msgtype = self._message(self.topics[role], int(stamps[j]), log_t[j])
        camera = self.cam0 if cam == 0 else self.cam1
        img = _grey(msg, msgtype, f"rosbag {self.bag}: {self.topics[role]} at {int(stamps[j])} ns")
        if img.shape != (camera.height_px, camera.width_px):
            raise DatasetError(f"rosbag {self.bag}: {role} image at {int(stamps[j])} ns is "
                               f"{img.shape[1]}x{img.shape[0]}, but the calibration says "
                               f"{camera.width_px}x{camera.height_px}")
        return img

    def _message(self, topic: str, stamp_ns: int, log_t_ns: int):
        if self._reader is None:
            self._reader = self._open_reader()
        reader = self._reader
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, t, raw in reader.messages(connections, start=log_t_ns,
                                                  stop=log_t_ns + 1):
            msg = reader.deserialize(raw, connection.msgtype)
            if _stamp_ns(msg.header, t) == stamp_ns:
                return msg, connection.msgtype
        raise DatasetError(f"rosbag {self.bag}: the {topic} message at {stamp_ns} ns is gone "
                           "(was the bag changed since it was opened?)")

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_reader"] = None
        return state

    # -- identity and description ---------------------------------------------------------------

    @property
    def data_version(self) -> str:
        """What else decides the recorded data, for feature caches: the bag's files (size and
        modification time), the topics and the calibration."""
        files = [self.bag] if self.bag.is_file() else sorted(self.bag.iterdir())
        parts = [f"{p.name}:{p.stat().st_size}:{p.stat().st_mtime_ns}" for p in files]
        parts += [f"{r}={t}" for r, t in self.topics.items()]
        parts += [repr(self.cam0), repr(self.cam1), repr(self.imu and self.imu.T_B_S)]
        digest = hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]
        return f"rosbag {digest}"

    def describe(self) -> list[str]:
        """Lines for ``mrsim data info``: the bag, the topics used and the rest."""
        lines = [f"rosbag        {self.format}, {sum(n for _, n in self.bag_topics.values())} "
                 f"messages on {len(self.bag_topics)} topics"]
        for role in ROLES:
            topic = self.topics.get(role)
            if topic is None:
                lines.append(f"  {role:<14}none")
            else:
                mt, n = self.bag_topics[topic]
                lines.append(f"  {role:<14}{topic} ({mt.replace('/msg/', '/')}, {n} messages)")
        others = [t for t in self.bag_topics if t not in self.topics.values()]
        if others:
            lines.append("  unused        " + ", ".join(others))
        where = ("EuRoC VI-sensor defaults (the bag carries no calibration; give "
                 "calibration: DIR to use your own)" if self.calibration.startswith("EuRoC")
                 else f"{self.calibration} (sensor.yaml files)")
        lines.append(f"calibration   {where}")
        if self.ground_truth_positions is not None and self.ground_truth_path is None:
            t_ns, xyz = self.ground_truth_positions
            length_m = float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())
            lines.append(f"gt positions  {len(t_ns)} points over {(t_ns[-1] - t_ns[0]) * 1e-9:.3f}"
                         f" s, path length {length_m:.2f} m, from {self.topics['ground_truth']} "
                         "(positions only: runs need a ground_truth: FILE)")
        return lines

    def __repr__(self) -> str:
        return (f"RosbagSequence({self.origin!r}, name={self.name!r}, "
                f"frames={len(self.frame_t_ns)})")


def _grey(msg, msgtype: str, where: str) -> np.ndarray:
    import cv2

    if msgtype == "sensor_msgs/msg/CompressedImage":
        img = cv2.imdecode(np.asarray(msg.data, dtype=np.uint8), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise DatasetError(f"{where}: cannot decode the compressed image ({msg.format})")
        return img
    encoding = str(msg.encoding)
    if encoding not in _GREY:
        raise DatasetError(f"{where}: image encoding '{encoding}' is not supported (allowed: "
                           f"{allowed_list(_GREY)})")
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    channels = _CHANNELS[encoding]
    data = np.asarray(msg.data, dtype=np.uint8)
    if step < width * channels or data.size < height * step:
        raise DatasetError(f"{where}: {data.size} bytes do not hold a {width}x{height} "
                           f"{encoding} image with a {step}-byte row step")
    rows = data[: height * step].reshape(height, step)[:, : width * channels]
    if channels == 1:
        return np.ascontiguousarray(rows)
    return cv2.cvtColor(rows.reshape(height, width, channels), getattr(cv2, _GREY[encoding]))


def _sequence_name(bag: Path) -> str:
    from mrsim.data.euroc import sequence_name

    return sequence_name(bag.with_suffix("") if bag.suffix == ".bag" else bag)
