"""Small SE(3) / SO(3) helpers on plain numpy arrays.

Conventions (docs/ARCHITECTURE.md): ``T_a_b`` is a 4x4 homogeneous matrix mapping points in
frame b to frame a; quaternions are ``xyzw`` (scipy and TUM order). Every function accepts one pose
``(4, 4)`` or a stack ``(N, 4, 4)`` (rotations ``(3, 3)`` or ``(N, 3, 3)``) and keeps that shape.
Yaw is the heading of the ZYX (yaw-pitch-roll) decomposition ``R = Rz(yaw) Ry(pitch) Rx(roll)``:
the rotation about gravity, which visual-inertial odometry cannot observe.
VINS-Mono fixes its initial yaw the same way. Beware: for EuRoC's IMU frame (x pointing up) the
ZYX yaw is near its singularity, so it jumps with small rotations; compare headings through
``yaw_of`` of *relative* rotations between gravity-aligned frames (``Rz``-only), where it is exact.
"""

from __future__ import annotations

import math

import numpy as np


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Homogeneous ``T`` from rotation ``R`` (..., 3, 3) and translation ``t`` (..., 3)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (..., 4, 4), using ``R^T`` instead of a general inverse."""
    T = np.asarray(T, dtype=np.float64)
    R_inv = np.swapaxes(T[..., :3, :3], -1, -2)
    return make_T(R_inv, -np.einsum("...ij,...j->...i", R_inv, T[..., :3, 3]))


def relative_T(T_w_a: np.ndarray, T_w_b: np.ndarray) -> np.ndarray:
    """``T_a_b = inv(T_w_a) @ T_w_b``: pose of b seen from a (for stacks, pairwise)."""
    return inv_T(T_w_a) @ np.asarray(T_w_b, dtype=np.float64)


def yaw_of(R: np.ndarray) -> np.ndarray | float:
    """Yaw in radians, (-pi, pi], of rotation(s) ``R`` (..., 3, 3) (or of the rotation of a T)."""
    R = np.asarray(R, dtype=np.float64)
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return float(yaw) if yaw.ndim == 0 else yaw


def Rz(yaw_rad) -> np.ndarray:
    """Rotation(s) about +z by ``yaw_rad`` (scalar -> (3, 3); (N,) -> (N, 3, 3))."""
    yaw = np.asarray(yaw_rad, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(yaw.shape + (3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def rotation_angle(R: np.ndarray) -> np.ndarray | float:
    """Angle in radians, [0, pi], of rotation(s) ``R`` (..., 3, 3); accurate for small angles."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape == (3, 3):  # scalar path: robots call this once per frame
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
        sin2 = math.sqrt((r21 - r12) ** 2 + (r02 - r20) ** 2 + (r10 - r01) ** 2)
        return math.atan2(sin2, r00 + r11 + r22 - 1.0)
    sin2 = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    cos2 = np.trace(R, axis1=-2, axis2=-1) - 1.0
    return np.arctan2(np.linalg.norm(sin2, axis=-1), cos2)


def tilt_between(R_w_a: np.ndarray, R_w_b: np.ndarray) -> np.ndarray | float:
    """Angle in radians between the world vertical seen from body a and from body b.

    Zero when two orientations differ only by a rotation about gravity (a yaw): the part of an
    attitude error that an IMU can observe. Works for any body-axis convention.
    """
    g_a = np.asarray(R_w_a, dtype=np.float64)[..., 2, :]
    g_b = np.asarray(R_w_b, dtype=np.float64)[..., 2, :]
    angle = np.arctan2(np.linalg.norm(np.cross(g_a, g_b), axis=-1), np.sum(g_a * g_b, axis=-1))
    return float(angle) if angle.ndim == 0 else angle


def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix(es) ``[v]x`` (..., 3, 3) of vector(s) (..., 3)."""
    v = np.asarray(v, dtype=np.float64)
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -v[..., 2], v[..., 1]
    K[..., 1, 0], K[..., 1, 2] = v[..., 2], -v[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -v[..., 1], v[..., 0]
    return K


def exp_so3(rotvec_rad: np.ndarray) -> np.ndarray:
    """Rotation matrix(es) (..., 3, 3) from rotation vector(s) (..., 3) in radians (Rodrigues).

    A zero vector gives the identity exactly.
    """
    v = np.asarray(rotvec_rad, dtype=np.float64)
    if v.shape == (3,):  # scalar path: robots call this once per frame
        x, y, z = v.tolist()
        angle = math.sqrt(x * x + y * y + z * z)
        if angle < 1e-8:
            a, b = 1.0 - angle * angle / 6.0, 0.5 - angle * angle / 24.0
        else:
            a, b = math.sin(angle) / angle, (1.0 - math.cos(angle)) / (angle * angle)
        return np.array(
            [
                [1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
                [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
                [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)],
            ]
        )
    angle = np.linalg.norm(v, axis=-1)[..., None, None]
    K = hat(v)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def quat_xyzw_to_R(quats_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix(es) from quaternion(s) ``xyzw`` (..., 4); normalised first."""
    q = np.asarray(quats_xyzw, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def R_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) ``xyzw`` (..., 4) of rotation matrix(es), with ``w >= 0``.

    Shepperd's method: per matrix, the largest of 4 w^2, 4 x^2, 4 y^2, 4 z^2 picks the
    numerically safe formula (no scipy call: messages encode one pose each, thousands a run).
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape == (3, 3) and np.isfinite(R).all():
        return _one_R_to_quat_xyzw(R)
    m = R.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    diag = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2], tr], axis=1)
    pick = np.argmax(diag, axis=1)  # 0..2: x, y or z largest; 3: w largest
    q = np.empty((len(m), 4))
    for i in range(3):
        sel = pick == i
        if not sel.any():
            continue
        j, k = (i + 1) % 3, (i + 2) % 3
        a = m[sel]
        s = 2.0 * np.sqrt(np.maximum(1.0 + a[:, i, i] - a[:, j, j] - a[:, k, k], 1e-300))
        q[sel, i] = 0.25 * s
        q[sel, j] = (a[:, j, i] + a[:, i, j]) / s
        q[sel, k] = (a[:, k, i] + a[:, i, k]) / s
        q[sel, 3] = (a[:, k, j] - a[:, j, k]) / s
    sel = pick == 3
    if sel.any():
        a = m[sel]
        s = 2.0 * np.sqrt(np.maximum(1.0 + tr[sel], 1e-300))
        q[sel, 3] = 0.25 * s
        q[sel, 0] = (a[:, 2, 1] - a[:, 1, 2]) / s
        q[sel, 1] = (a[:, 0, 2] - a[:, 2, 0]) / s
        q[sel, 2] = (a[:, 1, 0] - a[:, 0, 1]) / s
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(q[:, 3:4] < 0.0, -q, q)
    return q.reshape(R.shape[:-2] + (4,))


def _one_R_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """:func:`R_to_quat_xyzw` of one matrix in Python floats: the same operations in the same
    order, so the same bits, at a tenth of the cost of the array path for one pose."""
    m = R.tolist()
    tr = m[0][0] + m[1][1] + m[2][2]
    diag = [m[0][0], m[1][1], m[2][2], tr]
    pick = diag.index(max(diag))  # the first largest, as np.argmax
    q = [0.0] * 4
    if pick < 3:
        i = pick
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i][i] - m[j][j] - m[k][k], 1e-300))
        q[i] = 0.25 * s
        q[j] = (m[j][i] + m[i][j]) / s
        q[k] = (m[k][i] + m[i][k]) / s
        q[3] = (m[k][j] - m[j][k]) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 + tr, 1e-300))
        q = [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    q = [v / norm for v in q]
    if q[3] < 0.0:
        q = [-v for v in q]
    return np.array(q)


def T_from_pose(positions_xyz: np.ndarray, quats_xyzw: np.ndarray) -> np.ndarray:
    """Homogeneous poses from positions (..., 3) and quaternions ``xyzw`` (..., 4)."""
    return make_T(quat_xyzw_to_R(quats_xyzw), positions_xyz)


def pose_from_T(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (..., 3) and quaternions ``xyzw`` (..., 4) of homogeneous poses."""
    T = np.asarray(T, dtype=np.float64)
    return T[..., :3, 3].copy(), R_to_quat_xyzw(T[..., :3, :3])


def interpolate_T(t_s: np.ndarray, T: np.ndarray, t_query_s: np.ndarray) -> np.ndarray:
    """Poses at ``t_query_s`` (M,): linear in position, slerp in rotation, between the stamped
    poses ``T`` (N, 4, 4) at strictly increasing ``t_s`` (N,). Queries outside
    ``[t_s[0], t_s[-1]]`` raise ``ValueError``."""
    from scipy.spatial.transform import Rotation, Slerp

    t_s = np.asarray(t_s, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    t_query_s = np.atleast_1d(np.asarray(t_query_s, dtype=np.float64))
    if t_s.ndim != 1 or T.shape != (len(t_s), 4, 4):
        raise ValueError(f"need t_s (N,) and T (N, 4, 4), got {t_s.shape} and {T.shape}")
    if len(t_s) > 1 and np.any(np.diff(t_s) <= 0):
        raise ValueError("t_s must be strictly increasing")
    if t_query_s.size and (t_query_s.min() < t_s[0] or t_query_s.max() > t_s[-1]):
        raise ValueError(
            f"query times [{t_query_s.min()}, {t_query_s.max()}] s outside [{t_s[0]}, {t_s[-1]}] s"
        )
    if len(t_s) == 1:
        return np.repeat(T, len(t_query_s), axis=0)
    positions = np.stack([np.interp(t_query_s, t_s, T[:, k, 3]) for k in range(3)], axis=-1)
    rotations = Slerp(t_s, Rotation.from_matrix(T[:, :3, :3]))(t_query_s).as_matrix()
    return make_T(rotations, positions)
