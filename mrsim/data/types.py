"""Plain data types shared by every dataset source.

Conventions (docs/ARCHITECTURE.md): dataset timestamps are integer nanoseconds; ``T_a_b`` maps
points in frame b to frame a; quaternions are stored ``xyzw`` (scipy/TUM order) unless a name
says ``wxyz``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera with radial-tangential distortion, as in EuRoC's ``sensor.yaml``."""

    width_px: int
    height_px: int
    fu: float
    fv: float
    cu: float
    cv: float
    distortion_model: str = "radial-tangential"
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)  # k1, k2, p1, p2
    T_B_C: np.ndarray = field(default_factory=lambda: np.eye(4))  # camera -> body (IMU)
    rate_hz: float = 20.0

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fu, 0.0, self.cu], [0.0, self.fv, self.cv], [0.0, 0.0, 1.0]])

    @property
    def is_distorted(self) -> bool:
        return any(abs(d) > 0.0 for d in self.distortion)

    def __eq__(self, other: object) -> bool:  # ndarray field needs an explicit comparison
        if not isinstance(other, PinholeCamera):
            return NotImplemented
        return (
            (self.width_px, self.height_px, self.fu, self.fv, self.cu, self.cv)
            == (other.width_px, other.height_px, other.fu, other.fv, other.cu, other.cv)
            and self.distortion_model == other.distortion_model
            and tuple(self.distortion) == tuple(other.distortion)
            and np.allclose(self.T_B_C, other.T_B_C)
            and self.rate_hz == other.rate_hz
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class ImuData:
    """IMU samples: ``t_ns`` (N,) int64, ``gyro_rad_s`` (N,3), ``accel_m_s2`` (N,3), sensor frame."""

    t_ns: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    T_B_S: np.ndarray = field(default_factory=lambda: np.eye(4))
    gyro_noise_density: float = 1.6968e-4
    gyro_random_walk: float = 1.9393e-5
    accel_noise_density: float = 2.0e-3
    accel_random_walk: float = 3.0e-3
    rate_hz: float = 200.0

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


class Trajectory:
    """Timestamped poses ``T_world_body``: positions (N,3) and quaternions xyzw (N,4).

    ``pose_at(t_ns)`` interpolates: linear in position, slerp in rotation. Outside the covered
    time span it raises ``ValueError`` unless ``clamp=True``.

    Optional per-pose states, as in EuRoC's ground-truth CSV, are ``None`` when unknown:
    ``velocities_m_s`` (N,3, world frame), ``gyro_bias_rad_s`` and ``accel_bias_m_s2`` (N,3,
    IMU frame).
    """

    def __init__(
        self,
        t_ns: np.ndarray,
        positions_xyz: np.ndarray,
        quats_xyzw: np.ndarray,
        *,
        velocities_m_s: np.ndarray | None = None,
        gyro_bias_rad_s: np.ndarray | None = None,
        accel_bias_m_s2: np.ndarray | None = None,
    ):
        t_ns = np.asarray(t_ns, dtype=np.int64)
        positions_xyz = np.asarray(positions_xyz, dtype=np.float64).reshape(-1, 3)
        quats_xyzw = np.asarray(quats_xyzw, dtype=np.float64).reshape(-1, 4)
        extras = [
            None if a is None else np.asarray(a, dtype=np.float64).reshape(-1, 3)
            for a in (velocities_m_s, gyro_bias_rad_s, accel_bias_m_s2)
        ]
        lengths = {len(t_ns), len(positions_xyz), len(quats_xyzw)}
        lengths |= {len(a) for a in extras if a is not None}
        if len(lengths) != 1:
            raise ValueError("trajectory arrays differ in length")
        if len(t_ns) > 1 and np.any(np.diff(t_ns) <= 0):
            order = np.argsort(t_ns, kind="stable")
            keep = order[np.concatenate([[True], np.diff(t_ns[order]) > 0])]
            t_ns, positions_xyz, quats_xyzw = t_ns[keep], positions_xyz[keep], quats_xyzw[keep]
            extras = [None if a is None else a[keep] for a in extras]
        norms = np.linalg.norm(quats_xyzw, axis=1, keepdims=True)
        self.t_ns = t_ns
        self.positions_xyz = positions_xyz
        self.quats_xyzw = quats_xyzw / np.where(norms > 0, norms, 1.0)
        self.velocities_m_s, self.gyro_bias_rad_s, self.accel_bias_m_s2 = extras
        self._rot = None

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def t_start_ns(self) -> int:
        return int(self.t_ns[0])

    @property
    def t_end_ns(self) -> int:
        return int(self.t_ns[-1])

    @property
    def duration_s(self) -> float:
        return (self.t_end_ns - self.t_start_ns) * 1e-9

    @property
    def path_length_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.positions_xyz, axis=0), axis=1).sum())

    def _slerp(self):
        if self._rot is None:
            from scipy.spatial.transform import Rotation, Slerp

            rots = Rotation.from_quat(self.quats_xyzw)
            self._rot = (Slerp(self._relative_s(self.t_ns), rots) if len(self) > 1 else rots)
        return self._rot

    def _relative_s(self, t_ns: np.ndarray) -> np.ndarray:
        """Seconds since the first pose: float64 of epoch nanoseconds would keep only 256 ns."""
        return (t_ns - self.t_ns[0]) * 1e-9

    def covers(self, t_ns) -> np.ndarray:
        t = np.asarray(t_ns, dtype=np.int64)
        return (t >= self.t_ns[0]) & (t <= self.t_ns[-1])

    def interpolate(self, t_ns, clamp: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Positions (M,3) and quaternions xyzw (M,4) at the given times."""
        t = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
        if clamp:
            t = np.clip(t, self.t_ns[0], self.t_ns[-1])
        elif not np.all(self.covers(t)):
            bad = t[~self.covers(t)][0]
            raise ValueError(
                f"time {bad} ns outside the trajectory [{self.t_ns[0]}, {self.t_ns[-1]}] ns"
            )
        tf, xp = self._relative_s(t), self._relative_s(self.t_ns)
        pos = np.stack([np.interp(tf, xp, self.positions_xyz[:, k]) for k in range(3)], axis=1)
        if len(self) == 1:
            quat = np.repeat(self.quats_xyzw, len(t), axis=0)
        else:
            quat = self._slerp()(tf).as_quat()
        return pos, quat

    def pose_at(self, t_ns: int, clamp: bool = False) -> np.ndarray:
        """4x4 ``T_world_body`` at one timestamp."""
        from scipy.spatial.transform import Rotation

        pos, quat = self.interpolate([t_ns], clamp=clamp)
        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(quat[0]).as_matrix()
        T[:3, 3] = pos[0]
        return T

    def poses_at(self, t_ns, clamp: bool = False) -> np.ndarray:
        """(M,4,4) ``T_world_body`` at many timestamps."""
        from scipy.spatial.transform import Rotation

        pos, quat = self.interpolate(t_ns, clamp=clamp)
        T = np.tile(np.eye(4), (len(pos), 1, 1))
        T[:, :3, :3] = Rotation.from_quat(quat).as_matrix()
        T[:, :3, 3] = pos
        return T


class Sequence(ABC):
    """One robot's recording: stereo frames, IMU, ground truth, calibration.

    Subclasses: ``EurocSequence`` (an ASL folder on disk) and ``SyntheticSequence`` (rendered on
    demand). Frames are loaded lazily; ``frame_t_ns`` are cam0's timestamps.
    """

    name: str  # e.g. "MH_01"
    source: str  # "euroc" or "synthetic"
    origin: str  # where it came from: a folder path, or "synthetic:MH_01 (seed 0)"
    cam0: PinholeCamera
    cam1: PinholeCamera | None
    frame_t_ns: np.ndarray  # (F,) int64, cam0 timestamps
    imu: ImuData | None
    ground_truth: Trajectory  # T_world_body

    @abstractmethod
    def image(self, index: int, cam: int = 0) -> np.ndarray:
        """Grey uint8 image (H, W) of frame ``index`` from cam0 or cam1."""

    def depth(self, index: int) -> np.ndarray | None:
        """Per-pixel depth in metres (float32, H x W) of cam0, or None when unknown (real data)."""
        return None

    @property
    def has_depth(self) -> bool:
        return False

    @property
    def T_B_C0(self) -> np.ndarray:
        return self.cam0.T_B_C

    @property
    def T_C0_C1(self) -> np.ndarray | None:
        """cam1 -> cam0 (the stereo extrinsics)."""
        if self.cam1 is None:
            return None
        return np.linalg.inv(self.cam0.T_B_C) @ self.cam1.T_B_C

    def frames_with_ground_truth(self) -> np.ndarray:
        """Indices of cam0 frames inside the ground-truth time span (GT starts ~1 s late in EuRoC)."""
        return np.flatnonzero(self.ground_truth.covers(self.frame_t_ns))

    def T_world_cam0(self, index: int) -> np.ndarray:
        return self.ground_truth.pose_at(int(self.frame_t_ns[index])) @ self.cam0.T_B_C

    @property
    def duration_s(self) -> float:
        return (int(self.frame_t_ns[-1]) - int(self.frame_t_ns[0])) * 1e-9
