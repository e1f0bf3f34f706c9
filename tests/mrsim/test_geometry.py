"""SE(3)/SO(3) helpers: round trips, agreement with scipy, stacked and single shapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mrsim import geometry as g

angles = st.floats(-np.pi + 1e-6, np.pi - 1e-6)
small_vectors = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)


def random_T(rng: np.random.Generator, n: int) -> np.ndarray:
    R = Rotation.random(n, random_state=rng.integers(1 << 31)).as_matrix()
    return g.make_T(R, rng.normal(size=(n, 3)))


def test_make_T_single_and_stack():
    R = Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix()
    T = g.make_T(R, [1.0, 2.0, 3.0])
    assert T.shape == (4, 4)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    np.testing.assert_array_equal(T[:3, :3], R)
    assert g.make_T(np.stack([R, R]), np.zeros((2, 3))).shape == (2, 4, 4)


def test_inv_T_is_the_inverse():
    T = random_T(np.random.default_rng(0), 5)
    np.testing.assert_allclose(g.inv_T(T) @ T, np.tile(np.eye(4), (5, 1, 1)), atol=1e-12)
    np.testing.assert_allclose(g.inv_T(T[0]), np.linalg.inv(T[0]), atol=1e-12)


def test_relative_T():
    T = random_T(np.random.default_rng(1), 2)
    np.testing.assert_allclose(T[0] @ g.relative_T(T[0], T[1]), T[1], atol=1e-12)


@given(yaw=angles, pitch=st.floats(-1.4, 1.4), roll=st.floats(-3.0, 3.0))
def test_yaw_of_recovers_zyx_yaw(yaw, pitch, roll):
    R = g.Rz(yaw) @ Rotation.from_euler("YX", [pitch, roll]).as_matrix()
    assert g.yaw_of(R) == pytest.approx(yaw, abs=1e-9)
    assert g.yaw_of(g.Rz(-g.yaw_of(R)) @ R) == pytest.approx(0.0, abs=1e-9)


def test_Rz_matches_scipy_and_stacks():
    np.testing.assert_allclose(g.Rz(0.7), Rotation.from_euler("z", 0.7).as_matrix(), atol=1e-15)
    assert g.Rz(np.zeros(4)).shape == (4, 3, 3)
    np.testing.assert_array_equal(g.Rz(0.0), np.eye(3))


@given(small_vectors)
@settings(max_examples=50)
def test_exp_so3_and_rotation_angle_match_scipy(v):
    v = np.asarray(v)
    R_ref = Rotation.from_rotvec(v).as_matrix()
    np.testing.assert_allclose(g.exp_so3(v), R_ref, atol=1e-12)
    np.testing.assert_allclose(g.exp_so3(v[None])[0], R_ref, atol=1e-12)
    expected = Rotation.from_rotvec(v).magnitude()
    assert g.rotation_angle(R_ref) == pytest.approx(expected, abs=1e-9)
    assert g.rotation_angle(R_ref[None])[0] == pytest.approx(expected, abs=1e-9)


def test_exp_of_zero_is_identity_exactly_and_small_angles_are_accurate():
    np.testing.assert_array_equal(g.exp_so3(np.zeros(3)), np.eye(3))
    tiny = np.array([1e-9, -2e-9, 3e-10])
    np.testing.assert_allclose(g.exp_so3(tiny), Rotation.from_rotvec(tiny).as_matrix(), atol=1e-18)
    assert g.rotation_angle(g.exp_so3(tiny)) == pytest.approx(np.linalg.norm(tiny), rel=1e-6)


def test_tilt_between_ignores_yaw_and_sees_roll():
    R = Rotation.from_rotvec([0.3, -0.2, 1.0]).as_matrix()
    assert g.tilt_between(R, g.Rz(1.3) @ R) == pytest.approx(0.0, abs=1e-12)
    tilted = g.exp_so3(np.array([0.05, 0.0, 0.0])) @ R
    assert g.tilt_between(R, tilted) == pytest.approx(0.05, abs=1e-12)


def test_quaternion_round_trip_and_w_positive():
    rng = np.random.default_rng(2)
    q = Rotation.random(6, random_state=3).as_quat()
    R = g.quat_xyzw_to_R(q)
    q_back = g.R_to_quat_xyzw(R)
    assert np.all(q_back[:, 3] >= 0)
    np.testing.assert_allclose(np.abs(np.sum(q * q_back, axis=1)), 1.0, atol=1e-12)
    pos = rng.normal(size=(6, 3))
    pos_back, q2 = g.pose_from_T(g.T_from_pose(pos, q))
    np.testing.assert_allclose(pos_back, pos)
    np.testing.assert_allclose(g.quat_xyzw_to_R(q2), R, atol=1e-12)
    assert g.R_to_quat_xyzw(R[0]).shape == (4,)


def test_interpolate_T_endpoints_midpoint_and_bounds():
    T0 = g.make_T(np.eye(3), [0.0, 0.0, 0.0])
    T1 = g.make_T(g.Rz(1.0), [2.0, 0.0, 0.0])
    T = np.stack([T0, T1])
    out = g.interpolate_T([0.0, 1.0], T, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(out[0], T0, atol=1e-12)
    np.testing.assert_allclose(out[2], T1, atol=1e-12)
    np.testing.assert_allclose(out[1], g.make_T(g.Rz(0.5), [1.0, 0.0, 0.0]), atol=1e-12)
    with pytest.raises(ValueError, match="outside"):
        g.interpolate_T([0.0, 1.0], T, [1.5])
    with pytest.raises(ValueError, match="increasing"):
        g.interpolate_T([1.0, 0.0], T, [0.5])


def test_one_matrix_gives_the_same_bits_as_the_array_path():
    """The scalar path for one pose (the codec's) is the array path's arithmetic exactly."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    Rs = Rotation.random(3000, random_state=6).as_matrix()
    Rs = np.concatenate([Rs, [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]),
                              np.diag([-1.0, -1, 1])],
                         Rs[:500] + rng.normal(scale=1e-3, size=(500, 3, 3))])
    stacked = g.R_to_quat_xyzw(Rs)
    one = np.array([g.R_to_quat_xyzw(R) for R in Rs])
    assert one.tobytes() == stacked.tobytes()
    assert np.isnan(g.R_to_quat_xyzw(np.full((3, 3), np.nan))).all()  # not finite: array path
