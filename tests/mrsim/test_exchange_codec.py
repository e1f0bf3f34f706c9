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
    assert data[4] == 3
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


def _pinhole_keyframe(n: int = 400, nw: int = 150, seed: int = 1) -> KeyframeMessage:
    """Integer-pixel corners and stereo-like 3D points, as the robots make them."""
    rng = np.random.default_rng(seed)
    kps = np.column_stack([rng.integers(0, 752, n), rng.integers(0, 480, n)]).astype(np.float32)
    z = rng.uniform(0.5, 15.0, nw)
    uv = kps[:nw].astype(np.float64)
    pts = np.column_stack([(uv[:, 0] - 367.2) / 458.7 * z, (uv[:, 1] - 248.4) / 457.3 * z, z])
    desc = rng.integers(0, 256, (n, 32), dtype=np.uint8)
    return KeyframeMessage(0, 1, 2, np.eye(4), kps, pts.astype(np.float32), desc, 2, 256)


def test_lossless_predicts_points_from_keypoints_and_sends_integer_keypoints_small():
    msg = _pinhole_keyframe()
    data = msg.encode("lossless")
    out = decode(data)
    np.testing.assert_array_equal(out.keypoints_xy, msg.keypoints_xy)
    np.testing.assert_array_equal(out.points3d_cam, msg.points3d_cam)
    np.testing.assert_array_equal(out.descriptors, msg.descriptors)
    arrays = len(msg.encode()) - 84  # header + CRC
    # random descriptors stay 12,800 B; integer keypoints (<= 2.4 B each) and 3D points
    # predicted from them (z ~3 B + small residuals) leave under 40 % of the rest (the
    # version-2 packing, shuffle + zstd alone, left 57 % of it)
    assert len(data) - 85 < 12_800 + 0.40 * (arrays - 12_800)
    q = decode(msg.encode("quantised"))  # whole-pixel keypoints stay exact when quantised
    np.testing.assert_array_equal(q.keypoints_xy, msg.keypoints_xy)
    assert np.abs(q.points3d_cam - msg.points3d_cam).max() <= POINT_STEP_M / 2 + 1e-6


@pytest.mark.parametrize("case", ["nan", "not-pinhole", "tiny", "empty-window", "big-kp"])
def test_lossless_is_exact_on_any_arrays(case):
    msg = _pinhole_keyframe(n=40, nw=20, seed=3)
    kps, pts = msg.keypoints_xy.copy(), msg.points3d_cam.copy()
    if case == "nan":
        pts[3] = np.nan
        pts[4, 2] = 0.0
        pts[5, 0] = np.inf
    elif case == "not-pinhole":
        pts = np.random.default_rng(0).normal(size=pts.shape).astype(np.float32) * 1e6
    elif case == "tiny":
        kps, pts = kps[:1], pts[:1]
    elif case == "empty-window":
        pts = pts[:0]
    elif case == "big-kp":
        kps[0] = [70_000.0, -3.0]
    n = len(kps)
    m = KeyframeMessage(0, 1, 2, np.eye(4), kps, pts, msg.descriptors[:n], 2, 256)
    out = decode(m.encode("lossless"))
    np.testing.assert_array_equal(out.keypoints_xy.view(np.uint32), kps.view(np.uint32))
    np.testing.assert_array_equal(out.points3d_cam.view(np.uint32), pts.view(np.uint32))
    q = decode(m.encode("quantised"))
    assert q.points3d_cam.shape == pts.shape


# Messages written by the version-2 packing (before message version 3), from _keyframe(True,
# n=6, nw=2, seed=5): they still decode, to the same arrays.
_V2 = {
    "lossless": "4d524b460202000103001100000015cd5b0700000000000000000000f03f00000000000000c000000"
    "0000000e03f000000000000000000000000000000000000000000000000000000000000f03f020004000128b52ffd"
    "600800410800000000000000000000000000405800c0008090e00880c010fc178917b0c1ec5638225090434441444"
    "343434344424343de6d0a98e93c50cd7ab66852f5ccb35dabc1bf3f40c0bd3f7e3976aa6b833bad348bb5a93fc490"
    "0f8a8987f50f8c3b8efc8c4ce733da7d4597758c5cbdd130e147d9d82f7c5b70102d58b85f48d7dead24924b1fbe1"
    "ebedebe4b4f57ff8b313a8509618b87183ce5346b49e2c23348df4abd744e5c8bbd04b85d34c7f36d1eb5cdc25ec5"
    "599f4e006d2fb109fa75dc800fadcc557469c96f94eb69eebb60083412b52987ef702f53e2eb824bc02064cee95b3"
    "927060103514ace681e82642726b083f0478aaed1b2bc0e5d9443c9d372a980672b694c87cc38b470f8",
    "quantised": "4d524b460202000103001100000015cd5b0700000000000000000000f03f00000000000000c00000"
    "00000000e03f000000000000000000000000000000000000000000000000000000000000f03f020004000228b52ff"
    "d20e4210700c4eb89f80018c9b7014586010f1200120b0c0e06170106098340e978ace6f80615f2ff057e3976aa6b"
    "833bad348bb5a93fc4900f8a8987f50f8c3b8efc8c4ce733da7d4597758c5cbdd130e147d9d82f7c5b70102d58b85"
    "f48d7dead24924b1fbe1ebedebe4b4f57ff8b313a8509618b87183ce5346b49e2c23348df4abd744e5c8bbd04b85d"
    "34c7f36d1eb5cdc25ec5599f4e006d2fb109fa75dc800fadcc557469c96f94eb69eebb60083412b52987ef702f53e"
    "2eb824bc02064cee95b3927060103514ace681e82642726b083f0478aaed1b2bc0e5d9443c9d372a980672b694c87"
    "cc97e28ec6",
}


@pytest.mark.parametrize("method", ["lossless", "quantised"])
def test_version_2_messages_still_decode(method):
    msg = _keyframe(True, n=6, nw=2, seed=5)
    out = decode(bytes.fromhex(_V2[method]))
    tol = (0.0, 0.0) if method == "lossless" else (KEYPOINT_STEP_PX / 2, POINT_STEP_M / 2)
    assert np.abs(out.keypoints_xy - msg.keypoints_xy).max() <= tol[0] + 1e-6
    assert np.abs(out.points3d_cam - msg.points3d_cam).max() <= tol[1] + 1e-6
    np.testing.assert_array_equal(out.descriptors, msg.descriptors)
    assert msg.encode(method)[4] == 3  # new messages are version 3


def test_an_unknown_keyframe_version_is_one_codec_error():
    import struct
    import zlib

    body = bytearray(_keyframe().encode("lossless")[:-4])
    body[4] = 9
    with pytest.raises(CodecError, match="unknown keyframe message version 9"):
        decode(bytes(body) + struct.pack("<I", zlib.crc32(bytes(body))))
