"""Wire format of the messages only a decentralised team sends (little-endian, CRC32 last).

- HelloMessage (a beacon to the neighbours: the summary vector of what the robot holds):
  magic "MRHE" | u8 version | u16 robot id | u16 n | n x u32 globals held per origin robot
  (contiguous count: ids 0 .. count-1) | n x u32 loops held per verifying robot | u32 CRC32.
- LoopMessage (a verified loop, spread to the team): magic "MRLP" | u8 version | u16 verifier
  | u32 loop sequence of the verifier | u16 robot a | u32 kf a | u16 robot b | u32 kf b |
  7 x f64 T_a_b (body b in body a) | u16 inliers | f64 detection time s | u32 CRC32 (97 bytes).
- ResultMessage (an optimiser's result for one recipient): magic "MRRS" | u8 version |
  u16 optimiser | u16 recipient | u16 n | n x CorrectionMessage (mrsim.messages; each one
  robot's odometry frame in the recipient's own frame) | u32 CRC32.

Globals, requests, full keyframes and corrections are ``mrsim.messages`` bytes unchanged.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

from mrsim.messages import CodecError, CorrectionMessage, decode, pose_to_vec, vec_to_pose

HE_MAGIC, LP_MAGIC, RS_MAGIC = b"MRHE", b"MRLP", b"MRRS"
VERSION = 1
_HE = struct.Struct("<4sBHH")
_LP = struct.Struct("<4sBHIHIHI7dHd")
_RS = struct.Struct("<4sBHHH")
_CRC = struct.Struct("<I")
MAGICS = (HE_MAGIC, LP_MAGIC, RS_MAGIC)


def _seal(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def _open(data: bytes, magic: bytes, head: struct.Struct) -> tuple:
    if len(data) < head.size + _CRC.size or data[:4] != magic:
        raise CodecError(f"not a {magic.decode()} message ({len(data)} bytes)")
    if _CRC.unpack_from(data, len(data) - 4)[0] != zlib.crc32(data[:-4]):
        raise CodecError(f"{magic.decode()}: CRC mismatch")
    fields = head.unpack_from(data)
    if fields[1] != VERSION:
        raise CodecError(f"{magic.decode()}: unknown version {fields[1]}")
    return fields


@dataclass(frozen=True, eq=False)
class HelloMessage:
    robot_id: int
    globals_held: tuple[int, ...]  # per origin robot: ids 0 .. n-1 are held
    loops_held: tuple[int, ...]  # per verifying robot

    def encode(self) -> bytes:
        n = len(self.globals_held)
        return _seal(_HE.pack(HE_MAGIC, VERSION, self.robot_id, n)
                     + np.asarray(self.globals_held, "<u4").tobytes()
                     + np.asarray(self.loops_held, "<u4").tobytes())

    @classmethod
    def decode(cls, data: bytes) -> HelloMessage:
        _, _, robot, n = _open(data, HE_MAGIC, _HE)
        if len(data) != _HE.size + 8 * n + 4:
            raise CodecError(f"MRHE: {len(data)} bytes for {n} robots")
        v = np.frombuffer(data, "<u4", 2 * n, _HE.size)
        return cls(robot, tuple(int(x) for x in v[:n]), tuple(int(x) for x in v[n:]))


@dataclass(frozen=True, eq=False)
class LoopMessage:
    verifier: int
    seq: int
    robot_a: int
    kf_a: int
    robot_b: int
    kf_b: int
    T_a_b: np.ndarray  # body b in body a
    inliers: int
    t_detected_s: float

    def encode(self) -> bytes:
        return _seal(_LP.pack(LP_MAGIC, VERSION, self.verifier, self.seq, self.robot_a,
                              self.kf_a, self.robot_b, self.kf_b, *pose_to_vec(self.T_a_b),
                              min(int(self.inliers), 65535), float(self.t_detected_s)))

    @classmethod
    def decode(cls, data: bytes) -> LoopMessage:
        if len(data) != _LP.size + 4:
            raise CodecError(f"MRLP: {len(data)} bytes, expected {_LP.size + 4}")
        f = _open(data, LP_MAGIC, _LP)
        return cls(f[2], f[3], f[4], f[5], f[6], f[7], vec_to_pose(f[8:15]), f[15], f[16])


@dataclass(frozen=True, eq=False)
class ResultMessage:
    optimiser: int
    recipient: int
    corrections: tuple[CorrectionMessage, ...]

    def encode(self) -> bytes:
        body = b"".join(c.encode() for c in self.corrections)
        return _seal(_RS.pack(RS_MAGIC, VERSION, self.optimiser, self.recipient,
                              len(self.corrections)) + body)

    @classmethod
    def decode(cls, data: bytes) -> ResultMessage:
        _, _, opt, rcpt, n = _open(data, RS_MAGIC, _RS)
        body = data[_RS.size:-4]
        if n == 0 or len(body) % n:
            raise CodecError(f"MRRS: {len(body)} bytes of corrections for {n}")
        size = len(body) // n
        out = tuple(decode(body[i * size:(i + 1) * size]) for i in range(n))
        if not all(isinstance(c, CorrectionMessage) for c in out):
            raise CodecError("MRRS: an entry is not a correction")
        return cls(opt, rcpt, out)


def decode_any(data: bytes, descriptors: dict | None = None):
    """A decentralised-team message, or any ``mrsim.messages`` one."""
    magic = bytes(data[:4])
    if magic == HE_MAGIC:
        return HelloMessage.decode(data)
    if magic == LP_MAGIC:
        return LoopMessage.decode(data)
    if magic == RS_MAGIC:
        return ResultMessage.decode(data)
    return decode(data, descriptors)
