"""Multi-view training patches rendered from the procedural machine hall, for ``descriptors``.

The descriptors package never imports mrsim; this module is the bridge. It records pairs of
nearby views of a machine hall through the calibrated hall camera (:class:`HallCamera`: lamps,
auto-exposure, motion blur, EuRoC's lens distortion, sensor noise), finds each corner of view 1
in view 2 through the exact depth and the known poses, keeps it where it is not occluded there,
and cuts both patches from the raw frames at the descriptors' fixed support, as the simulator
does.

**Train/test rule (issue 12).** The hall is built with the ``hall-procedural`` recipe (the
calibrated materials without any photograph: the test world's ``hall`` recipe textures boxes
with crops of scikit-image's ``motorcycle_left/right``) and with another layout seed than the
hall the simulator flies (``WORLD_SEED + TRAINING_WORLD_SEED_OFFSET``); the recordings use
lighting states of their own (never those of a MH sequence). Nothing here reads an evaluation
sequence.

``python -m mrsim.data.synth.patch_pairs --pairs N --seed S --out FILE.npz`` writes the pairs
for ``python -m descriptors.ablation --world-pairs FILE.npz``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

PATCH_PAIRS_VERSION = 2  # 1: the glyph hall, pinhole renderer (the v1 models' 8,000 pairs)
TRAINING_WORLD_SEED_OFFSET = 7  # hall used for training patches = WORLD_SEED + this
TRAINING_RECIPE = "hall-procedural"
APPEARANCE_SHARES = (("euroc", 0.7), ("hard", 0.3))  # which camera/light preset records a view
LIGHTING_STATES = 12  # named lighting states per appearance ("train-0" ..), never an MH name
MAX_SPEED_MPS = 1.0  # camera motion during the exposure (motion blur), uniform up to these
MAX_TURN_RATE_DPS = 40.0
MIN_CLEARANCE_M = 0.4
DEPTH_TOLERANCE = 0.03  # relative depth mismatch in view 2 that counts as occluded
DEPTH_EDGE_RATIO = 1.03  # corners whose 3x3 depth varies more sit on an occlusion edge: dropped


def look_rotation(yaw_rad: float, pitch_rad: float, roll_rad: float) -> np.ndarray:
    """R_world_cam for a camera (x right, y down, z forward) looking along yaw/pitch (world z up)."""
    forward = np.array([np.cos(yaw_rad) * np.cos(pitch_rad), np.sin(yaw_rad) * np.cos(pitch_rad),
                        np.sin(pitch_rad)])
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


def correspondences(K, T_w_c1, T_w_c2, corners_xy, depth1, depth2):
    """Corners of view 1 (undistorted pixels of ``K``) seen unoccluded in view 2.

    ``depth1``, ``depth2``: exact depth (metres, NaN where nothing is seen) of the undistorted
    cameras. Returns (indices into ``corners_xy``, (M, 3) points in camera 2's frame). Corners on
    an occlusion edge (3x3 depth spread over ``DEPTH_EDGE_RATIO``) are left out: which surface
    they belong to is ambiguous.
    """
    height, width = depth2.shape
    u = np.clip(np.rint(corners_xy[:, 0]).astype(int), 1, depth1.shape[1] - 2)
    v = np.clip(np.rint(corners_xy[:, 1]).astype(int), 1, depth1.shape[0] - 2)
    window = np.stack([depth1[v + dv, u + du] for dv in (-1, 0, 1) for du in (-1, 0, 1)], axis=1)
    with np.errstate(invalid="ignore"):
        z1 = depth1[v, u].astype(np.float64)
        ok = np.isfinite(window).all(axis=1) & (z1 > 0)
        ok &= window.max(axis=1) <= DEPTH_EDGE_RATIO * window.min(axis=1)
    rays = np.linalg.inv(K) @ np.stack([corners_xy[:, 0], corners_xy[:, 1], np.ones(len(corners_xy))])
    X1 = rays * np.where(ok, z1, 1.0)  # (3, N) in camera 1
    T_c2_c1 = np.linalg.inv(T_w_c2) @ T_w_c1
    X2 = T_c2_c1[:3, :3] @ X1 + T_c2_c1[:3, 3:4]
    z2 = X2[2]
    ok &= z2 > 0.1
    uv2 = (K @ X2)[:2] / np.where(z2 > 0, z2, 1.0)
    ok &= (uv2[0] >= 0) & (uv2[0] <= width - 1) & (uv2[1] >= 0) & (uv2[1] <= height - 1)
    idx = np.flatnonzero(ok)
    seen = depth2[np.rint(uv2[1, idx]).astype(int), np.rint(uv2[0, idx]).astype(int)]
    with np.errstate(invalid="ignore"):
        visible = np.abs(seen / z2[idx] - 1.0) < DEPTH_TOLERANCE  # NaN (nothing seen) -> False
    idx = idx[visible]
    return idx, X2[:, idx].T


def project_raw(camera, points_cam: np.ndarray) -> np.ndarray:
    """(M, 2) raw (distorted) pixel positions of points in the camera's frame."""
    import cv2

    if not len(points_cam):
        return np.empty((0, 2))
    zero = np.zeros(3)
    uv, _ = cv2.projectPoints(np.asarray(points_cam, np.float64).reshape(-1, 1, 3), zero, zero,
                              camera.K, np.asarray(camera.distortion, np.float64))
    return uv.reshape(-1, 2)


def undistort_px(camera, points_xy: np.ndarray) -> np.ndarray:
    """Raw pixel positions -> undistorted pixels of ``camera.K`` (N, 2)."""
    import cv2

    if not len(points_xy):
        return np.empty((0, 2))
    pts = np.asarray(points_xy, np.float64).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-6)
    return cv2.undistortPoints(pts, camera.K, np.asarray(camera.distortion, np.float64),
                               R=None, P=camera.K, criteria=criteria).reshape(-1, 2)


def training_camera():
    """EuRoC cam0 as the calibrated appearances declare it (its intrinsics, extrinsics, lens)."""
    from mrsim.data.synth.appearance import EUROC_CAM0_DISTORTION
    from mrsim.data.synth.sequence import T_B_C0, euroc_camera

    return euroc_camera(T_B_C0, EUROC_CAM0_DISTORTION)


class _Recorder:
    """Records views of the training hall through the hall camera of each appearance, each
    view under one of ``LIGHTING_STATES`` named lighting states and a random motion."""

    def __init__(self, world, camera, seed: int):
        from mrsim.data.synth.appearance import get_appearance
        from mrsim.data.synth.hall_camera import HallCamera

        self.names = [name for name, _ in APPEARANCE_SHARES]
        self.shares = np.array([share for _, share in APPEARANCE_SHARES])
        self.cameras = {name: HallCamera(world, camera, get_appearance(name), seed)
                        for name in self.names}
        self._lighting: dict = {}

    def _lighting_state(self, appearance: str, index: int):
        from mrsim.data.synth.lighting import lighting_state

        key = (appearance, index)
        if key not in self._lighting:
            cam = self.cameras[appearance]
            self._lighting[key] = lighting_state(f"train-{index}", cam.appearance)
        return self._lighting[key]

    def record(self, T_world_cam: np.ndarray, rng: np.random.Generator, stamp: int):
        """(raw uint8 frame, exact undistorted depth) of one randomly lit, moving view."""
        from scipy.spatial.transform import Rotation

        name = self.names[int(rng.choice(len(self.names), p=self.shares))]
        lighting = self._lighting_state(name, int(rng.integers(LIGHTING_STATES)))
        velocity = rng.normal(size=3)
        velocity *= rng.uniform(0.0, MAX_SPEED_MPS) / np.linalg.norm(velocity)
        omega = rng.normal(size=3)
        omega *= np.radians(rng.uniform(0.0, MAX_TURN_RATE_DPS)) / np.linalg.norm(omega)

        def pose_at(dt_s: float) -> np.ndarray:
            T = T_world_cam.copy()
            T[:3, :3] = Rotation.from_rotvec(omega * dt_s).as_matrix() @ T_world_cam[:3, :3]
            T[:3, 3] += velocity * dt_s
            return T

        raw, depth, _ = self.cameras[name].record(
            T_world_cam, lighting, t_s=float(rng.uniform(0.0, 60.0)), stamp=stamp, pose_at=pose_at)
        return raw, depth


def cache_key(n_pairs: int, seed: int, support_px: float, corners_per_view: int, world) -> dict:
    from mrsim.data.synth.hall_camera import HALL_CAMERA_VERSION
    from mrsim.data.synth.sequence import RENDER_VERSION

    return {"what": "descriptor-world-pairs", "version": PATCH_PAIRS_VERSION, "n": int(n_pairs),
            "seed": int(seed), "support_px": float(support_px), "corners": int(corners_per_view),
            "world": world.key, "render": RENDER_VERSION, "hall_camera": HALL_CAMERA_VERSION,
            "appearances": repr(APPEARANCE_SHARES), "lighting_states": LIGHTING_STATES,
            "motion": [MAX_SPEED_MPS, MAX_TURN_RATE_DPS],
            "filters": [MIN_CLEARANCE_M, DEPTH_TOLERANCE, DEPTH_EDGE_RATIO]}


def world_patch_pairs(n_pairs: int, *, seed: int, support_px: float = 32.0,
                      corners_per_view: int = 300):
    """``n_pairs`` multi-view patch pairs (a ``descriptors.patchdata.PatchPairs``) from the
    training hall, cached in ``$MRSIM_CACHE/descriptor-data``."""
    from descriptors.corners import detect_corners
    from descriptors.patchdata import PatchPairs, concat_pairs
    from descriptors.patches import extract_patches, support_border_px
    from mrsim.cache import ArrayCache
    from mrsim.data.synth.world import WORLD_SEED, build_world

    world = build_world(WORLD_SEED + TRAINING_WORLD_SEED_OFFSET, TRAINING_RECIPE)
    key = cache_key(n_pairs, seed, support_px, corners_per_view, world)
    cache = ArrayCache("descriptor-data")
    hit = cache.get(key)
    if hit is not None:
        return PatchPairs(hit["anchors"], hit["positives"], hit["point_ids"])
    camera = training_camera()
    recorder = _Recorder(world, camera, seed)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 4242]))
    margin = support_border_px(support_px)
    width, height = int(camera.width_px), int(camera.height_px)
    parts, total, view_pair = [], 0, 0
    while total < n_pairs and view_pair < 50 * max(n_pairs, 1):
        T1, T2 = random_view_pair(rng, world)
        img1, depth1 = recorder.record(T1, rng, stamp=2 * view_pair)
        img2, depth2 = recorder.record(T2, rng, stamp=2 * view_pair + 1)
        view_pair += 1
        corners = detect_corners(img1, corners_per_view, border_px=margin).astype(np.float64)
        if len(corners) == 0:
            continue
        idx, X2 = correspondences(camera.K, T1, T2, undistort_px(camera, corners), depth1, depth2)
        uv2 = project_raw(camera, X2)
        inside = ((uv2[:, 0] >= margin) & (uv2[:, 0] <= width - 1 - margin)
                  & (uv2[:, 1] >= margin) & (uv2[:, 1] <= height - 1 - margin))
        idx, uv2 = idx[inside], uv2[inside]
        if idx.size == 0:
            continue
        a = extract_patches(img1, corners[idx], support_px=support_px)
        p = extract_patches(img2, uv2, support_px=support_px)
        parts.append(PatchPairs(a, p, view_pair * 100_000 + idx.astype(np.int64)))
        total += idx.size
    pairs = concat_pairs(parts)
    pairs = pairs.subset(np.arange(min(len(pairs), n_pairs)))
    cache.put(key, {"anchors": pairs.anchors, "positives": pairs.positives, "point_ids": pairs.point_ids})
    return pairs


def save_pairs(pairs, path: Path, meta: dict) -> None:
    """The pairs as one ``.npz`` (anchors, positives, point_ids, meta as JSON), written atomically."""
    import json

    from mrsim.atomic import atomic_write

    atomic_write(path, lambda f: np.savez(f, anchors=pairs.anchors, positives=pairs.positives,
                                          point_ids=pairs.point_ids,
                                          meta=json.dumps(meta, sort_keys=True)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, required=True, help="number of patch pairs")
    parser.add_argument("--seed", type=int, required=True, help="data seed (views, lighting, motion)")
    parser.add_argument("--support-px", type=float, default=32.0)
    parser.add_argument("--out", type=Path, required=True, help="FILE.npz")
    ns = parser.parse_args(argv)
    if ns.pairs < 1:
        parser.error(f"--pairs must be >= 1, got {ns.pairs}")
    pairs = world_patch_pairs(ns.pairs, seed=ns.seed, support_px=ns.support_px)
    meta = {"what": "descriptor training pairs from the procedural machine hall",
            "pairs": len(pairs), "seed": ns.seed, "support_px": ns.support_px,
            "recipe": TRAINING_RECIPE, "version": PATCH_PAIRS_VERSION}
    save_pairs(pairs, ns.out, meta)
    print(f"{len(pairs)} pairs of {len(np.unique(pairs.point_ids))} points -> {ns.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
