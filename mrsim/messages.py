"""Binary wire format of the messages robots and the server exchange.

The encoded length IS the bandwidth charged, so the format is compact and explicit:

KeyframeMessage (version 1), little-endian::

    magic "MRKF" | u8 version | u8 descriptor code | u16 descriptor bits | u16 robot id
    u32 keyframe id | i64 t_ns | 7 x f64 odometry pose T_odom_body (tx ty tz qx qy qz qw)
    u16 n_window | u16 n_extra
    (n_window + n_extra) x 2 f32 keypoints_xy  (window features first)
    n_window x 3 f32 points3d_cam  (3D points of the window features, cam0 frame, metres)
    (n_window + n_extra) x descriptor  (packed bits, or f32 per component for float descriptors)
    u32 CRC32 of everything before it

CorrectionMessage: magic "MRCO" | u8 version | u16 robot id | u32 sequence | u32 based-on keyframe id
| u16 map id | 7 x f64 T_map_odom | u32 CRC32.

``decode`` rejects truncated or corrupted bytes with :class:`CodecError` (the server counts and logs
them; it never crashes on them).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

from mrsim.geometry import R_to_quat_xyzw, quat_xyzw_to_R

KF_MAGIC = b"MRKF"
CO_MAGIC = b"MRCO"
VERSION = 1
_KF_HEAD = struct.Struct("<4sBBHHIq7dHH")
_CO = struct.Struct("<4sBHIIH7d")
_CRC = struct.Struct("<I")


class CodecError(ValueError):
    """Bytes that are not a valid message (truncated, corrupted, unknown version)."""


def pose_to_vec(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([T[:3, 3], R_to_quat_xyzw(T[:3, :3])])


def vec_to_pose(v) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_xyzw_to_R(np.asarray(v[3:7], dtype=np.float64))
    T[:3, 3] = v[:3]
    return T


@dataclass(frozen=True, eq=False)
class KeyframeMessage:
    robot_id: int
    keyframe_id: int
    t_ns: int
    T_odom_body: np.ndarray  # 4x4, the robot's odometry estimate at this keyframe
    keypoints_xy: np.ndarray  # (N, 2) float32, window features first
    points3d_cam: np.ndarray  # (n_window, 3) float32, cam0 frame
    descriptors: np.ndarray  # (N, bits/8) uint8 or (N, D) float32
    descriptor_code: int
    descriptor_bits: int

    @property
    def n_window(self) -> int:
        return int(self.points3d_cam.shape[0])

    @property
    def n_features(self) -> int:
        return int(self.keypoints_xy.shape[0])

    def encode(self) -> bytes:
        n = self.n_features
        nw = self.n_window
        if nw > n:
            raise ValueError("more 3D points than keypoints")
        head = _KF_HEAD.pack(
            KF_MAGIC, VERSION, self.descriptor_code, self.descriptor_bits, self.robot_id,
            self.keyframe_id, int(self.t_ns), *pose_to_vec(self.T_odom_body), nw, n - nw,
        )
        desc = np.ascontiguousarray(self.descriptors)
        if desc.dtype == np.uint8:
            if desc.shape != (n, self.descriptor_bits // 8):
                raise ValueError(f"descriptor array {desc.shape} does not match {n} x {self.descriptor_bits} bits")
        else:
            desc = desc.astype("<f4")
            if desc.shape[0] != n or desc.shape[1] * 32 != self.descriptor_bits:
                raise ValueError(f"descriptor array {desc.shape} does not match {n} x {self.descriptor_bits} bits")
        body = b"".join([
            head,
            np.ascontiguousarray(self.keypoints_xy, dtype="<f4").tobytes(),
            np.ascontiguousarray(self.points3d_cam, dtype="<f4").tobytes(),
            desc.tobytes(),
        ])
        return body + _CRC.pack(zlib.crc32(body))


@dataclass(frozen=True, eq=False)
class CorrectionMessage:
    robot_id: int
    sequence: int
    keyframe_id: int  # the newest keyframe of this robot the correction is based on
    map_id: int  # merged-map group the robot belongs to
    T_map_odom: np.ndarray

    def encode(self) -> bytes:
        body = _CO.pack(CO_MAGIC, VERSION, self.robot_id, self.sequence, self.keyframe_id,
                        self.map_id, *pose_to_vec(self.T_map_odom))
        return body + _CRC.pack(zlib.crc32(body))


def _check_crc(data: bytes) -> bytes:
    if len(data) < _CRC.size:
        raise CodecError(f"truncated message: {len(data)} bytes")
    body, (crc,) = data[:-_CRC.size], _CRC.unpack(data[-_CRC.size:])
    if zlib.crc32(body) != crc:
        raise CodecError("CRC32 mismatch: corrupted message")
    return body


def decode(data: bytes, binary_by_code: dict[int, bool] | None = None):
    """Decode a keyframe or correction message. ``binary_by_code`` says, per descriptor code,
    whether descriptors are packed bits (default) or float32."""
    data = bytes(data)
    if len(data) < 4:
        raise CodecError(f"truncated message: {len(data)} bytes")
    magic = data[:4]
    if magic == CO_MAGIC:
        if len(data) != _CO.size + _CRC.size:
            raise CodecError(f"correction message of {len(data)} bytes, expected {_CO.size + _CRC.size}")
        body = _check_crc(data)
        _, ver, rid, seq, kf, map_id, *v = _CO.unpack(body)
        if ver != VERSION:
            raise CodecError(f"unknown correction message version {ver}")
        return CorrectionMessage(rid, seq, kf, map_id, vec_to_pose(v))
    if magic != KF_MAGIC:
        raise CodecError(f"unknown message magic {magic!r}")
    if len(data) < _KF_HEAD.size + _CRC.size:
        raise CodecError(f"truncated keyframe message: {len(data)} bytes")
    body = _check_crc(data)
    _, ver, code, bits, rid, kf, t_ns, *rest = _KF_HEAD.unpack_from(body)
    if ver != VERSION:
        raise CodecError(f"unknown keyframe message version {ver}")
    pose, (nw, ne) = rest[:7], rest[7:]
    n = nw + ne
    binary = True if binary_by_code is None else binary_by_code.get(code, True)
    desc_bytes = n * (bits // 8)
    expected = _KF_HEAD.size + n * 8 + nw * 12 + desc_bytes
    if len(body) != expected:
        raise CodecError(f"keyframe message body of {len(body)} bytes, header says {expected}")
    off = _KF_HEAD.size
    kps = np.frombuffer(body, "<f4", n * 2, off).reshape(n, 2).astype(np.float32)
    off += n * 8
    pts = np.frombuffer(body, "<f4", nw * 3, off).reshape(nw, 3).astype(np.float32)
    off += nw * 12
    if binary:
        desc = np.frombuffer(body, np.uint8, desc_bytes, off).reshape(n, bits // 8).copy()
    else:
        desc = np.frombuffer(body, "<f4", n * bits // 32, off).reshape(n, bits // 32).astype(np.float32)
    return KeyframeMessage(rid, kf, t_ns, vec_to_pose(pose), kps, pts, desc, code, bits)


# Stable wire codes of the known descriptors; any other name gets a code derived from its name.
DESCRIPTOR_CODES = {
    "orb256": 1, "brief256": 2, "sift128": 3, "student64": 4, "student64-nodistill": 5,
    "teacher128": 6, "hardnet64": 7, "sosnet64": 8, "hynet64": 9, "hardnet128": 10,
    "sosnet128": 11, "hynet128": 12,
}


def descriptor_code(name: str) -> int:
    code = DESCRIPTOR_CODES.get(name)
    return code if code is not None else 128 + zlib.crc32(name.encode()) % 127
