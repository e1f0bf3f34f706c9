"""Issue 13: the codec of the new message kinds and of compressed keyframes."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.compression import KEYPOINT_STEP_PX, POINT_STEP_M, shuffle, unshuffle
from mrsim.messages import (
    CodecError,
    GlobalMessage,
    KeyframeMessage,
    OdometryMessage,
    RequestMessage,
    decode,
)


def _keyframe(binary: bool = True, n: int = 120, nw: int = 50, seed: int = 0) -> KeyframeMessage:
    rng = np.random.default_rng(seed)
    kps = rng.integers(0, 752, (n, 2)).astype(np.float32) + rng.integers(0, 8, (n, 2)) / 8
    pts = (rng.normal(size=(nw, 3)) * [2, 1, 3] + [0, 0, 5]).astype(np.float32)
    desc = (rng.integers(0, 256, (n, 32), dtype=np.uint8) if binary
            else rng.normal(size=(n, 64)).astype(np.float32))
    T = np.eye(4)
    T[:3, 3] = [1.0, -2.0, 0.5]
    return KeyframeMessage(3, 17, 123_456_789, T, kps.astype(np.float32), pts, desc, 2,
                           256 if binary else 64 * 32)


def test_uncompressed_keyframes_keep_the_version_1_bytes():
    msg = _keyframe()
    data = msg.encode()
    assert data == msg.encode("none")
    assert data[4] == 1  # version byte
    assert len(data) == 4 + 1 + 1 + 2 + 2 + 4 + 8 + 56 + 2 + 2 + 120 * 8 + 50 * 12 + 120 * 32 + 4


@pytest.mark.parametrize("binary", [True, False])
def test_lossless_gives_back_exactly_the_arrays(binary):
    msg = _keyframe(binary)
    data = msg.encode("lossless")
    assert data[4] == 2
    out = decode(data, {2: binary})
    np.testing.assert_array_equal(out.keypoints_xy, msg.keypoints_xy)
    np.testing.assert_array_equal(out.points3d_cam, msg.points3d_cam)
    np.testing.assert_array_equal(out.descriptors, msg.descriptors)
    np.testing.assert_array_equal(out.T_odom_body, decode(msg.encode(), {2: binary}).T_odom_body)
    assert (out.keyframe_id, out.robot_id, out.t_ns) == (17, 3, 123_456_789)


@pytest.mark.parametrize("binary", [True, False])
def test_quantised_keeps_values_within_half_a_step_and_is_smaller(binary):
    msg = _keyframe(binary)
    out = decode(msg.encode("quantised"), {2: binary})
    assert np.abs(out.keypoints_xy - msg.keypoints_xy).max() <= KEYPOINT_STEP_PX / 2 + 1e-6
    assert np.abs(out.points3d_cam - msg.points3d_cam).max() <= POINT_STEP_M / 2 + 1e-6
    if binary:
        np.testing.assert_array_equal(out.descriptors, msg.descriptors)
    else:
        np.testing.assert_allclose(out.descriptors, msg.descriptors, rtol=1e-3, atol=1e-3)
    assert len(msg.encode("quantised")) < len(msg.encode("lossless")) < len(msg.encode())


def test_shuffle_round_trips():
    a = np.arange(10, dtype="<f4") * 1.5
    assert np.array_equal(unshuffle(shuffle(a), "<f4", 10), a)


@pytest.mark.parametrize("method", ["lossless", "quantised"])
def test_a_corrupted_compressed_keyframe_is_a_codec_error(method):
    data = bytearray(_keyframe().encode(method))
    data[len(data) // 2] ^= 0xFF
    with pytest.raises(CodecError, match="CRC"):
        decode(bytes(data))
    # a frame that passes the CRC but does not decompress (a bad sender) is caught too
    import struct
    import zlib

    body = bytes(data[:-4])[:90] + b"garbage"
    with pytest.raises(CodecError):
        decode(body + struct.pack("<I", zlib.crc32(body)))


def test_global_message_round_trip_and_size():
    ids = np.array([5, 70, 900, 31_000], np.int32)
    w = np.array([0.1, 0.2, 0.3, 0.4])
    g = GlobalMessage(1, 42, 99, np.eye(4), ids, w)
    data = g.encode()
    assert len(data) == 78 + 6 * 4 + 4
    out = decode(data)
    np.testing.assert_array_equal(out.word_ids, ids)
    np.testing.assert_allclose(out.weights, w, atol=1e-4)
    assert (out.robot_id, out.keyframe_id, out.t_ns) == (1, 42, 99)
    assert len(g.encode("lossless")) <= len(data)  # compressed only where it pays
    np.testing.assert_array_equal(decode(g.encode("lossless")).word_ids, ids)


def test_request_and_odometry_round_trip():
    r = decode(RequestMessage(2, 7, (3, 9, 11)).encode())
    assert isinstance(r, RequestMessage) and r.keyframe_ids == (3, 9, 11) and r.sequence == 7
    T = np.eye(4)
    T[:3, 3] = [1, 2, 3]
    o = decode(OdometryMessage(2, 5, 10, T).encode())
    assert isinstance(o, OdometryMessage) and o.keyframe_id == 5
    np.testing.assert_allclose(o.T_odom_body, T)
    assert len(OdometryMessage(2, 5, 10, T).encode()) == 79


@pytest.mark.parametrize("make", [
    lambda: RequestMessage(2, 7, (3, 9)).encode(),
    lambda: OdometryMessage(2, 5, 10, np.eye(4)).encode(),
    lambda: GlobalMessage(1, 2, 3, np.eye(4), np.array([1, 2]), np.array([.5, .5])).encode(),
])
def test_corrupted_or_truncated_new_messages_are_codec_errors(make):
    data = make()
    flipped = bytearray(data)
    flipped[-6] ^= 0x01
    for bad in (bytes(flipped), data[:-3], data[:6]):
        with pytest.raises(CodecError):
            decode(bad)
