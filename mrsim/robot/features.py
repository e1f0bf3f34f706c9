"""Keyframe features: corners on cam0, their depth, and descriptors; cached per frame.

The "window" features (first ``window`` corners that have a depth) mirror VINS-Mono's tracked
sliding-window features: 2D keypoint, 3D point and descriptor. The "extra" corners carry a 2D
keypoint and a descriptor only. Depth comes from the synthetic renderer (noise-free in the cache;
stereo-like noise is added per run from the robot's random stream) or, for real EuRoC folders, from
stereo matching on rectified cam0/cam1.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from mrsim.cache import ArrayCache, file_token, key_text
from mrsim.config.scenario import FeatureSpec
from mrsim.data.types import Sequence

FEATURES_VERSION = 1  # bump when extraction changes, so caches are not reused wrongly

_DEFAULT_MIN_DISTANCE_PX = FeatureSpec().min_distance_px
# placeholders of a frame's time and pose in a store's key template: no key holds them
_T_MARK, _POSE_MARK = "\0t_ns\0", "\0pose\0"
_T_MARK_TEXT, _POSE_MARK_TEXT = json.dumps(_T_MARK), json.dumps(_POSE_MARK)


@dataclass(frozen=True, eq=False)
class FrameFeatures:
    keypoints_xy: np.ndarray  # (N, 2) float32, window features first
    depth_m: np.ndarray  # (n_window,) float32, depth along the optical axis of the feature camera
    descriptors: np.ndarray  # (N, bytes) uint8 or (N, D) float32
    n_window: int

    @property
    def n_features(self) -> int:
        return int(self.keypoints_xy.shape[0])


class FeatureCamera:
    """What features are measured in: the (rectified, undistorted) cam0 of a sequence. A
    sequence with depth (synthetic) but a distorted cam0 is undistorted onto cam0's own ``K``,
    the frame its depth is given in."""

    def __init__(self, sequence: Sequence):
        self.sequence = sequence
        self._rect = None
        cam = sequence.cam0
        self.T_B_C = cam.T_B_C  # feature camera -> body
        self._undistort = None
        if sequence.has_depth or sequence.cam1 is None:
            self.K = cam.K
            self.baseline_m = None
            if cam.is_distorted:  # raw frames go through the undistortion real frames get
                import cv2

                size = (int(cam.width_px), int(cam.height_px))
                self._undistort = cv2.initUndistortRectifyMap(
                    cam.K, np.asarray(cam.distortion, np.float64), None, cam.K, size,
                    cv2.CV_16SC2)
        else:
            from mrsim.data.rectify import stereo_rectification

            self._rect = stereo_rectification(cam, sequence.cam1, sequence.T_C0_C1)
            self.K = self._rect.K_rect
            self.baseline_m = self._rect.baseline_m
            T_C0_rect = np.eye(4)
            T_C0_rect[:3, :3] = self._rect.R0.T
            self.T_B_C = cam.T_B_C @ T_C0_rect

    def images(self, index: int) -> tuple[np.ndarray, np.ndarray | None]:
        img0 = self.sequence.image(index, 0)
        if self._undistort is not None:
            import cv2

            return cv2.remap(img0, *self._undistort, cv2.INTER_LINEAR), None
        if self._rect is None:
            return img0, None
        img1 = self.sequence.image(index, 1)
        return self._rect.rectify(img0, 0), self._rect.rectify(img1, 1)


def stereo_depth(img0: np.ndarray, img1: np.ndarray, kps: np.ndarray, fx: float, baseline_m: float,
                 max_depth_m: float) -> np.ndarray:
    """Depth of each keypoint by Lucas-Kanade tracking along the rectified epipolar line (NaN if
    none): VINS-Fusion's stereo approach."""
    import cv2

    if len(kps) == 0:
        return np.zeros(0, np.float32)
    p0 = kps.reshape(-1, 1, 2).astype(np.float32)
    p1, st, _ = cv2.calcOpticalFlowPyrLK(img0, img1, p0, None, winSize=(21, 21), maxLevel=3)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(img1, img0, p1, None, winSize=(21, 21), maxLevel=3)
    p1 = p1.reshape(-1, 2)
    ok = (st.ravel() == 1) & (st2.ravel() == 1)
    ok &= np.linalg.norm(back.reshape(-1, 2) - kps, axis=1) < 0.5
    ok &= np.abs(p1[:, 1] - kps[:, 1]) < 1.5
    disparity = kps[:, 0] - p1[:, 0]
    ok &= disparity > fx * baseline_m / max_depth_m
    depth = np.full(len(kps), np.nan, np.float32)
    depth[ok] = fx * baseline_m / disparity[ok]
    return depth


def sequence_identity(sequence: Sequence) -> str:
    return f"{sequence.source}|{sequence.origin}|{getattr(sequence, 'data_version', '')}"


def weights_token(descriptor_name: str) -> str | None:
    """Digest of a CNN descriptor's shipped weights, or of a plugin's package version and
    weights (None for classical descriptors), so retrained weights never reuse features cached
    with the old ones."""
    from descriptors.weights import WEIGHTS_DIR

    path = WEIGHTS_DIR / f"{descriptor_name}.pt"
    if path.is_file():
        return file_token(path)
    from descriptors import DescriptorError, default_registry  # plugins, torchscript: files

    try:
        return default_registry().info(descriptor_name).digest
    except DescriptorError:  # not a registered name: nothing to digest
        return None


def _pose_tokens(sequence: Sequence) -> list[str]:
    """Per frame, a digest of its ground-truth pose, so a changed trajectory never reuses old
    features (frames outside the ground truth get the nearest pose)."""
    import hashlib

    T = sequence.ground_truth.poses_at(sequence.frame_t_ns, clamp=True)
    return [hashlib.sha1(np.round(t, 9).tobytes()).hexdigest()[:16] for t in T]


def extract_features(sequence: Sequence, camera: FeatureCamera, index: int, descriptor,
                     spec: FeatureSpec) -> FrameFeatures:
    """Detect, describe and measure depth for one frame (no cache)."""
    from descriptors import detect_corners

    img0, img1 = camera.images(index)
    n_total = spec.window + spec.extra
    # detect a margin more, since some corners have no depth or cannot be described
    corners = detect_corners(img0, int(n_total * 1.3) + 10, min_distance_px=spec.min_distance_px)
    kept, desc = descriptor.compute(img0, corners)
    kps = corners[kept]
    if sequence.has_depth:
        dmap = sequence.depth(index)
        u = np.clip(np.rint(kps[:, 0]).astype(int), 0, dmap.shape[1] - 1)
        v = np.clip(np.rint(kps[:, 1]).astype(int), 0, dmap.shape[0] - 1)
        depth = dmap[v, u].astype(np.float32)
    elif img1 is not None:
        depth = stereo_depth(img0, img1, kps, camera.K[0, 0], camera.baseline_m, spec.max_depth_m)
    else:
        depth = np.full(len(kps), np.nan, np.float32)
    has_depth = np.isfinite(depth) & (depth > 0.1) & (depth < spec.max_depth_m)
    win = np.flatnonzero(has_depth)[: spec.window]
    rest = np.setdiff1d(np.arange(len(kps)), win, assume_unique=True)[: spec.extra]
    order = np.concatenate([win, rest]).astype(np.int64)
    return FrameFeatures(kps[order].astype(np.float32), depth[win].astype(np.float32),
                         desc[order], int(len(win)))


class FeatureStore:
    """Features of one (sequence, descriptor, settings), extracted once and cached on disk."""

    def __init__(self, sequence: Sequence, descriptor_name: str, spec: FeatureSpec,
                 descriptor=None):
        self.sequence = sequence
        self.descriptor_name = descriptor_name
        self.spec = spec
        self._camera: FeatureCamera | None = None
        self._descriptor = descriptor  # given (shared by stores), else made on first use
        self._cache = ArrayCache("features")
        self._tokens: list[str] | None = None
        self._weights = weights_token(descriptor_name)
        self._identity: dict | None = None
        self._template: str | None = None

    @property
    def descriptor(self):
        """The descriptor object (``descriptor_name``'s), or None before the first extraction."""
        return self._descriptor

    @property
    def camera(self) -> FeatureCamera:
        if self._camera is None:
            self._camera = FeatureCamera(self.sequence)
        return self._camera

    def identity(self) -> dict:
        """What every frame's cache key shares: sequence, descriptor and settings (a fresh
        dict; worked out once per store, since a warm run asks for it per keyframe)."""
        if self._identity is None:
            self._identity = self._make_identity()
        return dict(self._identity)

    def _make_identity(self) -> dict:
        key = {
            "v": FEATURES_VERSION, "seq": sequence_identity(self.sequence),
            "desc": self.descriptor_name,
            "window": self.spec.window, "extra": self.spec.extra,
            "max_depth_m": self.spec.max_depth_m,
        }
        if self._weights is not None:
            key["weights"] = self._weights
        if self.spec.min_distance_px != _DEFAULT_MIN_DISTANCE_PX:  # keys made before it existed
            key["min_distance_px"] = self.spec.min_distance_px
        return key

    def _key(self, index: int) -> dict:
        key = self.identity()
        key["t_ns"] = int(self.sequence.frame_t_ns[index])
        key["pose"] = self._pose_token(index)
        return key

    def _pose_token(self, index: int) -> str:
        if self._tokens is None:
            self._tokens = _pose_tokens(self.sequence)
        return self._tokens[index]

    def _key_text(self, index: int) -> str:
        """``key_text(self._key(index))``, filled into a template made once per store (a warm
        run looks up every keyframe, some twice)."""
        if self._template is None:
            self._template = key_text({**self.identity(), "t_ns": _T_MARK, "pose": _POSE_MARK})
        return (self._template
                .replace(_T_MARK_TEXT, str(int(self.sequence.frame_t_ns[index])), 1)
                .replace(_POSE_MARK_TEXT, json.dumps(self._pose_token(index)), 1))

    def get(self, index: int) -> FrameFeatures:
        key = self._key(index)
        hit = self._cache.get(key, self._key_text(index))
        if hit is not None:
            return FrameFeatures(hit["kps"], hit["depth"], hit["desc"], int(hit["n_window"]))
        if self._descriptor is None:
            from descriptors import default_registry

            self._descriptor = default_registry().make(self.descriptor_name)
        f = extract_features(self.sequence, self.camera, index, self._descriptor, self.spec)
        self._cache.put(key, {"kps": f.keypoints_xy, "depth": f.depth_m, "desc": f.descriptors,
                              "n_window": np.array(f.n_window)})
        return f

    def is_cached(self, index: int) -> bool:
        return self._cache.path(self._key(index), self._key_text(index)).exists()


def noisy_points3d(f: FrameFeatures, K: np.ndarray, spec: FeatureSpec, rng: np.random.Generator,
                   add_noise: bool = True) -> np.ndarray:
    """Back-project window features with stereo-like depth noise: sigma_z = z^2 s_d / (f b)."""
    z = f.depth_m.astype(np.float64)
    if add_noise and spec.depth_noise_px > 0 and len(z):
        sigma = z**2 * spec.depth_noise_px / (K[0, 0] * spec.stereo_baseline_m)
        z = np.clip(z + rng.normal(size=len(z)) * sigma, 0.1, None)
    uv = f.keypoints_xy[: f.n_window].astype(np.float64)
    x = (uv[:, 0] - K[0, 2]) / K[0, 0] * z
    y = (uv[:, 1] - K[1, 2]) / K[1, 1] * z
    return np.stack([x, y, z], axis=1).astype(np.float32)
