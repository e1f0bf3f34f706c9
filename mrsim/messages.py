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

KeyframeMessage, compressed (version 3; ``exchange.compression`` lossless / quantised): the same
header with version 3, then u8 compression code (1 lossless, 2 quantised), then the arrays packed
by :mod:`mrsim.compression` (one Zstandard frame: keypoints as integers where they are, 3D
points as z plus the residual of x, y against a pinhole prediction), then u32 CRC32 of
everything before it. Version 2 (the same framing, the arrays packed without prediction:
:mod:`mrsim.compression_v2`) still decodes; nothing writes it. Uncompressed keyframes stay
version 1, byte for byte.

CorrectionMessage: magic "MRCO" | u8 version | u16 robot id | u32 sequence | u32 based-on keyframe id
| u16 map id | 7 x f64 T_map_odom | u32 CRC32.

Two-stage exchange (``exchange.strategy: two-stage``):

- GlobalMessage (the keyframe's place-recognition signature and its odometry pose): magic "MRGL" |
  u8 version | u8 compression code | u16 robot id | u32 keyframe id | i64 t_ns | 7 x f64
  T_odom_body | u16 n_words | payload | u32 CRC32; payload: n_words x u32 word-id gaps (sorted
  ids, first id then differences) and n_words x u16 weights (fractions of the largest, /65535),
  Zstandard-compressed when the code is not 0 (only where that is smaller). 78 + 6 n_words + 4
  bytes uncompressed (466 B with 64 words).
- RequestMessage (server -> robot: send these full keyframes): magic "MRRQ" | u8 version |
  u16 robot id | u32 request sequence | u16 n | n x u32 keyframe id | u32 CRC32 (17 + 4 n bytes).
- OdometryMessage (a keyframe's pose alone, when the adaptive sender skips the keyframe):
  magic "MROD" | u8 version | u16 robot id | u32 keyframe id | i64 t_ns | 7 x f64 | u32 CRC32
  (79 bytes).

``decode`` rejects truncated or corrupted bytes with :class:`CodecError` (the server counts and logs
them; it never crashes on them).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

from mrsim.compression import (
    COMPRESSION_CODES,
    COMPRESSION_NAMES,
    CompressionError,
    pack_arrays,
    unpack_arrays,
    zstd_compress,
    zstd_decompress,
)
from mrsim.geometry import R_to_quat_xyzw, quat_xyzw_to_R

KF_MAGIC = b"MRKF"
CO_MAGIC = b"MRCO"
GL_MAGIC = b"MRGL"
RQ_MAGIC = b"MRRQ"
OD_MAGIC = b"MROD"
VERSION = 1
VERSION_COMPRESSED = 3  # keyframes whose arrays are compressed (mrsim.compression)
VERSION_COMPRESSED_V2 = 2  # the first packing: decoded (mrsim.compression_v2), never written
_KF_HEAD = struct.Struct("<4sBBHHIq7dHH")
_CO = struct.Struct("<4sBHIIH7d")
_GL_HEAD = struct.Struct("<4sBBHIq7dH")
_RQ_HEAD = struct.Struct("<4sBHIH")
_OD = struct.Struct("<4sBHIq7d")
_U8 = struct.Struct("<B")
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

    def encode(self, compression: str = "none") -> bytes:
        """The wire bytes; ``compression`` none (version 1), lossless or quantised (version 2)."""
        n = self.n_features
        nw = self.n_window
        if nw > n:
            raise ValueError("more 3D points than keypoints")
        code = COMPRESSION_CODES[compression]
        head = _KF_HEAD.pack(
            KF_MAGIC, VERSION if code == 0 else VERSION_COMPRESSED, self.descriptor_code,
            self.descriptor_bits, self.robot_id, self.keyframe_id, int(self.t_ns),
            *pose_to_vec(self.T_odom_body), nw, n - nw,
        )
        desc = np.ascontiguousarray(self.descriptors)
        if desc.dtype == np.uint8:
            if desc.shape != (n, self.descriptor_bits // 8):
                raise ValueError(f"descriptor array {desc.shape} does not match {n} x {self.descriptor_bits} bits")
        else:
            desc = desc.astype("<f4")
            if desc.shape[0] != n or desc.shape[1] * 32 != self.descriptor_bits:
                raise ValueError(f"descriptor array {desc.shape} does not match {n} x {self.descriptor_bits} bits")
        if code:
            body = head + _U8.pack(code) + pack_arrays(
                np.asarray(self.keypoints_xy, np.float32), np.asarray(self.points3d_cam, np.float32),
                desc, compression)
            return body + _CRC.pack(zlib.crc32(body))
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


@dataclass(frozen=True, eq=False)
class GlobalMessage:
    """A keyframe's place-recognition signature (the heaviest BoW words, L1-normalised) and its
    odometry pose: what the two-stage exchange sends first."""

    robot_id: int
    keyframe_id: int
    t_ns: int
    T_odom_body: np.ndarray
    word_ids: np.ndarray  # (W,) sorted unique
    weights: np.ndarray  # (W,) L1-normalised

    def encode(self, compression: str = "none") -> bytes:
        ids = np.asarray(self.word_ids, np.int64)
        w = np.asarray(self.weights, np.float64)
        if len(ids) > 0xFFFF:
            raise ValueError(f"{len(ids)} words: at most 65535")
        gaps = np.diff(ids, prepend=0).astype("<u4")
        top = float(w.max()) if len(w) else 0.0
        wq = np.rint(w / top * 0xFFFF).astype("<u2") if top > 0 else np.zeros(len(w), "<u2")
        payload = gaps.tobytes() + wq.tobytes()
        code = COMPRESSION_CODES[compression]
        if code:  # compressed only where it pays: a short signature is smaller raw
            packed = zstd_compress(payload)
            payload, code = (packed, code) if len(packed) < len(payload) else (payload, 0)
        head = _GL_HEAD.pack(GL_MAGIC, VERSION, code, self.robot_id, self.keyframe_id,
                             int(self.t_ns), *pose_to_vec(self.T_odom_body), len(ids))
        body = head + payload
        return body + _CRC.pack(zlib.crc32(body))


@dataclass(frozen=True, eq=False)
class RequestMessage:
    """Server -> robot: send the full keyframes ``keyframe_ids``."""

    robot_id: int
    sequence: int
    keyframe_ids: tuple[int, ...]

    def encode(self) -> bytes:
        body = _RQ_HEAD.pack(RQ_MAGIC, VERSION, self.robot_id, self.sequence,
                             len(self.keyframe_ids))
        body += np.asarray(self.keyframe_ids, "<u4").tobytes()
        return body + _CRC.pack(zlib.crc32(body))


@dataclass(frozen=True, eq=False)
class OdometryMessage:
    """A keyframe's odometry pose alone (keeps the pose graph connected when features are not
    sent)."""

    robot_id: int
    keyframe_id: int
    t_ns: int
    T_odom_body: np.ndarray

    def encode(self) -> bytes:
        body = _OD.pack(OD_MAGIC, VERSION, self.robot_id, self.keyframe_id, int(self.t_ns),
                        *pose_to_vec(self.T_odom_body))
        return body + _CRC.pack(zlib.crc32(body))


def _check_crc(data: bytes) -> bytes:
    if len(data) < _CRC.size:
        raise CodecError(f"truncated message: {len(data)} bytes")
    body, (crc,) = data[:-_CRC.size], _CRC.unpack(data[-_CRC.size:])
    if zlib.crc32(body) != crc:
        raise CodecError("CRC32 mismatch: corrupted message")
    return body


def decode(data: bytes, binary_by_code: dict[int, bool] | None = None):
    """Decode any message (keyframe, correction, global, request, odometry). ``binary_by_code``
    says, per descriptor code, whether descriptors are packed bits (default) or float32."""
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
    if magic in _DECODERS:
        return _DECODERS[magic](data)
    if magic != KF_MAGIC:
        raise CodecError(f"unknown message magic {magic!r}")
    if len(data) < _KF_HEAD.size + _CRC.size:
        raise CodecError(f"truncated keyframe message: {len(data)} bytes")
    body = _check_crc(data)
    _, ver, code, bits, rid, kf, t_ns, *rest = _KF_HEAD.unpack_from(body)
    if ver not in (VERSION, VERSION_COMPRESSED, VERSION_COMPRESSED_V2):
        raise CodecError(f"unknown keyframe message version {ver}")
    pose, (nw, ne) = rest[:7], rest[7:]
    n = nw + ne
    binary = True if binary_by_code is None else binary_by_code.get(code, True)
    if ver in (VERSION_COMPRESSED, VERSION_COMPRESSED_V2):
        return _decode_compressed(body, (rid, kf, t_ns, pose, nw, n, code, bits), binary, ver)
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


def _decode_compressed(body: bytes, head: tuple, binary: bool, ver: int) -> KeyframeMessage:
    rid, kf, t_ns, pose, nw, n, code, bits = head
    if len(body) < _KF_HEAD.size + 1:
        raise CodecError("truncated compressed keyframe message")
    (method,) = _U8.unpack_from(body, _KF_HEAD.size)
    if method not in COMPRESSION_NAMES or method == 0:
        raise CodecError(f"unknown compression code {method}")
    cols = bits // 8 if binary else bits // 32
    unpack = unpack_arrays
    if ver == VERSION_COMPRESSED_V2:
        from mrsim.compression_v2 import unpack_arrays_v2 as unpack
    try:
        kps, pts, desc = unpack(body[_KF_HEAD.size + 1:], n, nw, cols, binary,
                                COMPRESSION_NAMES[method])
    except CompressionError as exc:
        raise CodecError(f"compressed keyframe message: {exc}") from None
    return KeyframeMessage(rid, kf, t_ns, vec_to_pose(pose), kps, pts, desc, code, bits)


def _decode_global(data: bytes) -> GlobalMessage:
    if len(data) < _GL_HEAD.size + _CRC.size:
        raise CodecError(f"truncated global message: {len(data)} bytes")
    body = _check_crc(data)
    _, ver, comp, rid, kf, t_ns, *rest = _GL_HEAD.unpack_from(body)
    if ver != VERSION:
        raise CodecError(f"unknown global message version {ver}")
    pose, n = rest[:7], rest[7]
    payload = body[_GL_HEAD.size:]
    if comp not in COMPRESSION_NAMES:
        raise CodecError(f"unknown compression code {comp}")
    if comp:
        try:
            payload = zstd_decompress(payload, 6 * n)
        except CompressionError as exc:
            raise CodecError(f"global message: {exc}") from None
    if len(payload) != 6 * n:
        raise CodecError(f"global message payload of {len(payload)} bytes, header says {6 * n}")
    ids = np.cumsum(np.frombuffer(payload, "<u4", n, 0).astype(np.int64)).astype(np.int32)
    wq = np.frombuffer(payload, "<u2", n, 4 * n).astype(np.float64)
    total = wq.sum()
    return GlobalMessage(rid, kf, t_ns, vec_to_pose(pose), ids, wq / total if total > 0 else wq)


def _decode_request(data: bytes) -> RequestMessage:
    if len(data) < _RQ_HEAD.size + _CRC.size:
        raise CodecError(f"truncated request message: {len(data)} bytes")
    body = _check_crc(data)
    _, ver, rid, seq, n = _RQ_HEAD.unpack_from(body)
    if ver != VERSION:
        raise CodecError(f"unknown request message version {ver}")
    if len(body) != _RQ_HEAD.size + 4 * n:
        raise CodecError(f"request message body of {len(body)} bytes, header says "
                         f"{_RQ_HEAD.size + 4 * n}")
    ids = np.frombuffer(body, "<u4", n, _RQ_HEAD.size)
    return RequestMessage(rid, seq, tuple(int(k) for k in ids))


def _decode_odometry(data: bytes) -> OdometryMessage:
    if len(data) != _OD.size + _CRC.size:
        raise CodecError(f"odometry message of {len(data)} bytes, expected {_OD.size + _CRC.size}")
    body = _check_crc(data)
    _, ver, rid, kf, t_ns, *v = _OD.unpack(body)
    if ver != VERSION:
        raise CodecError(f"unknown odometry message version {ver}")
    return OdometryMessage(rid, kf, t_ns, vec_to_pose(v))


_DECODERS = {GL_MAGIC: _decode_global, RQ_MAGIC: _decode_request, OD_MAGIC: _decode_odometry}


# Stable wire codes of the known descriptors; any other name gets a code derived from its name.
DESCRIPTOR_CODES = {
    "orb256": 1, "brief256": 2, "sift128": 3, "student64": 4, "student64-nodistill": 5,
    "teacher128": 6, "hardnet64": 7, "sosnet64": 8, "hynet64": 9, "hardnet128": 10,
    "sosnet128": 11, "hynet128": 12,
}


def descriptor_code(name: str) -> int:
    code = DESCRIPTOR_CODES.get(name)
    return code if code is not None else 128 + zlib.crc32(name.encode()) % 127
