"""Multi-view training patches from mrsim's synthetic world, for the ``descriptors`` package.

The descriptors package never imports mrsim; this module renders pairs of nearby camera views
of a synthetic hall (a different seed from the hall the simulator flies, so descriptors are
not trained on the scenes they are tested in), finds each corner of view 1 in view 2 through
the rendered depth and the known poses, keeps it when it is not occluded there, and cuts both
patches at the descriptors' fixed support. The CLI hands the arrays to the training.
"""

from __future__ import annotations

import numpy as np

TRAINING_WORLD_SEED_OFFSET = 7  # hall used for training patches = WORLD_SEED + this
MIN_CLEARANCE_M = 0.4
DEPTH_TOLERANCE = 0.03  # relative inverse-depth mismatch that counts as occluded


def _camera():
    from mrsim.data.types import PinholeCamera

    return PinholeCamera(752, 480, 458.654, 457.296, 367.215, 248.375)  # EuRoC cam0, undistorted


def look_rotation(yaw_rad: float, pitch_rad: float, roll_rad: float) -> np.ndarray:
    """R_world_cam for a camera (x right, y down, z forward) looking along yaw/pitch (world z up)."""
    forward = np.array([np.cos(yaw_rad) * np.cos(pitch_rad), np.sin(yaw_rad) * np.cos(pitch_rad), np.sin(pitch_rad)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    R = np.stack([right, down, forward], axis=1)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    return R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def random_view_pair(rng: np.random.Generator, world) -> tuple[np.ndarray, np.ndarray]:
    """Two overlapping camera poses ``T_world_cam`` inside the hall's free corridors."""
    from mrsim.data.synth.layout import CORRIDORS

    while True:
        corridor = CORRIDORS[int(rng.integers(len(CORRIDORS)))]
        a, b = np.array(corridor.a_xy), np.array(corridor.b_xy)
        xy = a + rng.random() * (b - a) + rng.normal(0.0, 0.3 * corridor.radius_m, 2)
        c1 = np.array([xy[0], xy[1], rng.uniform(0.2, 2.2)])
        yaw = rng.uniform(-np.pi, np.pi)
        pitch = np.radians(rng.uniform(-25.0, 10.0))
        R1 = look_rotation(yaw, pitch, np.radians(rng.normal(0.0, 3.0)))
        step = rng.normal(size=3)
        c2 = c1 + step / np.linalg.norm(step) * rng.uniform(0.15, 0.9)
        R2 = look_rotation(
            yaw + np.radians(rng.uniform(-20.0, 20.0)),
            pitch + np.radians(rng.uniform(-8.0, 8.0)),
            np.radians(rng.normal(0.0, 5.0)),
        )
        if np.all(world.clearance_m(np.stack([c1, c2])) > MIN_CLEARANCE_M):
            return _pose(R1, c1), _pose(R2, c2)


def correspondences(K, T_w_c1, T_w_c2, corners_xy, inv_depth1, inv_depth2, border_px):
    """Corners of view 1 seen unoccluded in view 2: (indices into corners, (M, 2) positions in 2)."""
    height, width = inv_depth2.shape
    u, v = np.rint(corners_xy[:, 0]).astype(int), np.rint(corners_xy[:, 1]).astype(int)
    rho = inv_depth1[v, u].astype(np.float64)
    ok = rho > 0
    rays = np.linalg.inv(K) @ np.stack([corners_xy[:, 0], corners_xy[:, 1], np.ones(len(corners_xy))])
    X1 = rays / np.where(ok, rho, 1.0)  # (3, N) in camera 1
    T_c2_c1 = np.linalg.inv(T_w_c2) @ T_w_c1
    X2 = T_c2_c1[:3, :3] @ X1 + T_c2_c1[:3, 3:4]
    z2 = X2[2]
    ok &= z2 > 0.1
    uv2 = (K @ X2)[:2] / np.where(z2 > 0, z2, 1.0)
    ok &= (uv2[0] >= border_px) & (uv2[0] <= width - 1 - border_px)
    ok &= (uv2[1] >= border_px) & (uv2[1] <= height - 1 - border_px)
    idx = np.flatnonzero(ok)
    ui, vi = np.rint(uv2[0, idx]).astype(int), np.rint(uv2[1, idx]).astype(int)
    seen = inv_depth2[vi, ui].astype(np.float64)
    visible = np.abs(seen * z2[idx] - 1.0) < DEPTH_TOLERANCE
    idx = idx[visible]
    return idx, uv2[:, idx].T


def world_patch_pairs(
    n_pairs: int, *, seed: int, support_px: float = 32.0, corners_per_view: int = 300
):
    """``n_pairs`` multi-view patch pairs (a ``descriptors.patchdata.PatchPairs``), cached."""
    from descriptors.patchdata import PatchPairs, concat_pairs, photometric_change
    from descriptors.patches import extract_patches, support_border_px
    from descriptors.corners import detect_corners
    from mrsim.cache import ArrayCache
    from mrsim.data.synth.render import Renderer
    from mrsim.data.synth.world import WORLD_SEED, build_world

    key = {"what": "descriptor-world-pairs", "version": 1, "n": int(n_pairs), "seed": int(seed),
           "support_px": float(support_px), "corners": int(corners_per_view),
           "world_seed": WORLD_SEED + TRAINING_WORLD_SEED_OFFSET}
    cache = ArrayCache("descriptor-data")
    hit = cache.get(key)
    if hit is not None:
        return PatchPairs(hit["anchors"], hit["positives"], hit["point_ids"])
    world = build_world(WORLD_SEED + TRAINING_WORLD_SEED_OFFSET)
    camera = _camera()
    renderer = Renderer(world, camera)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 4242]))
    margin = support_border_px(support_px)
    parts, total, view_pair = [], 0, 0
    while total < n_pairs and view_pair < 50 * max(n_pairs, 1):
        T1, T2 = random_view_pair(rng, world)
        img1, inv1 = renderer.render(T1)
        img2, inv2 = renderer.render(T2)
        corners = detect_corners(img1, corners_per_view, border_px=margin).astype(np.float64)
        view_pair += 1
        if len(corners) == 0:
            continue
        idx, uv2 = correspondences(camera.K, T1, T2, corners, inv1, inv2, margin)
        if idx.size == 0:
            continue
        img2 = photometric_change(img2, rng)
        a = extract_patches(img1, corners[idx], support_px=support_px)
        p = extract_patches(img2, uv2, support_px=support_px)
        parts.append(PatchPairs(a, p, view_pair * 100_000 + idx.astype(np.int64)))
        total += idx.size
    pairs = concat_pairs(parts)
    pairs = pairs.subset(np.arange(min(len(pairs), n_pairs)))
    cache.put(key, {"anchors": pairs.anchors, "positives": pairs.positives, "point_ids": pairs.point_ids})
    return pairs
