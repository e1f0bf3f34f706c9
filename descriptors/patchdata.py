"""Training patch pairs without downloads, HPatches-style.

Each source image (scikit-image's bundled samples and procedural textures) is warped by random
homographies with photometric changes. Corners come from :func:`descriptors.detect_corners`,
the simulator's own detector, and the patches are cut at the fixed support of the CNN
descriptors, so training and use agree. A pair is the same surface point seen in the source
and in a warped view; every pair carries a ``point_id`` so that a batch never holds the same
point twice (it would be a false negative for the hardest-negative losses).

No evaluation sequence (HPatches, Oxford) is ever used here.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from descriptors.corners import detect_corners
from descriptors.errors import DescriptorError
from descriptors.patches import DEFAULT_PATCH_PX, DEFAULT_SUPPORT_PX, extract_patches

# Real photographs that ship inside scikit-image's and matplotlib's wheels (no download).
# TRAIN/TEST RULE: never an image that textures the simulator's world (the realistic halls use
# crops of scikit-image's motorcycle_left/right, see FORBIDDEN_IMAGES) nor evaluation data.
TRAIN_IMAGES = (
    "astronaut", "brick", "camera", "chelsea", "clock", "coins", "grass", "gravel",
    "hubble_deep_field", "immunohistochemistry", "moon", "page", "retina", "text", "cell",
    "grace_hopper",
)
# the shipped v1 models (issue 5) were trained on these too, before the realistic world used them
V1_TRAIN_IMAGES = TRAIN_IMAGES[:-1] + ("motorcycle_left", "motorcycle_right")
FORBIDDEN_IMAGES = ("motorcycle_left", "motorcycle_right")
VALIDATION_IMAGES = ("coffee", "rocket")


@dataclass(frozen=True)
class PatchPairs:
    """anchors, positives: (N, P, P) uint8; point_ids: (N,) int64, one per surface point."""

    anchors: np.ndarray
    positives: np.ndarray
    point_ids: np.ndarray

    def __len__(self) -> int:
        return int(self.point_ids.shape[0])

    def subset(self, index: np.ndarray) -> PatchPairs:
        return PatchPairs(self.anchors[index], self.positives[index], self.point_ids[index])


def concat_pairs(parts: Sequence[PatchPairs]) -> PatchPairs:
    """Join pair sets, renumbering point ids so that different sets never share one."""
    parts = [p for p in parts if len(p)]
    if not parts:
        return PatchPairs(
            np.empty((0, DEFAULT_PATCH_PX, DEFAULT_PATCH_PX), np.uint8),
            np.empty((0, DEFAULT_PATCH_PX, DEFAULT_PATCH_PX), np.uint8),
            np.empty(0, np.int64),
        )
    ids, offset = [], 0
    for p in parts:
        _, inverse = np.unique(p.point_ids, return_inverse=True)
        ids.append(inverse.astype(np.int64) + offset)
        offset += int(inverse.max()) + 1
    return PatchPairs(
        np.concatenate([p.anchors for p in parts]),
        np.concatenate([p.positives for p in parts]),
        np.concatenate(ids),
    )


@dataclass(frozen=True)
class PatchDataConfig:
    corners_per_image: int = 300
    views_per_image: int = 6
    textures: int = 16
    texture_size_px: int = 384
    max_rotation_deg: float = 20.0  # relative in-plane rotation of a view
    max_scale: float = 1.25  # views are scaled by a factor in [1/max_scale, max_scale]
    perspective: float = 0.06  # corner jitter of the homography, as a fraction of the size
    pair_rotation_prob: float = 0.3  # rotation augmentation: both patches turned by one angle
    photometric: bool = True
    support_px: float = DEFAULT_SUPPORT_PX
    patch_px: int = DEFAULT_PATCH_PX
    images: tuple[str, ...] = TRAIN_IMAGES

    def __post_init__(self) -> None:
        bad = [name for name in self.images if name in FORBIDDEN_IMAGES]
        if bad:
            raise DescriptorError(
                f"train config: data.images lists {bad[0]!r}, which textures the simulator's world; "
                f"allowed: any bundled sample but {', '.join(FORBIDDEN_IMAGES)}"
            )


def sample_image(name: str) -> np.ndarray:
    """A bundled sample photograph (scikit-image's, or matplotlib's ``grace_hopper``) as uint8 grey."""
    import cv2
    import skimage.data

    if name in ("motorcycle_left", "motorcycle_right"):
        left, right, _ = skimage.data.stereo_motorcycle()
        image = left if name == "motorcycle_left" else right
    elif name == "grace_hopper":  # matplotlib's bundled sample photograph
        import matplotlib.cbook

        with matplotlib.cbook.get_sample_data("grace_hopper.jpg") as f:
            image = cv2.imdecode(np.frombuffer(f.read(), np.uint8), cv2.IMREAD_GRAYSCALE)
    else:
        loader = getattr(skimage.data, name, None)
        if loader is None:
            raise DescriptorError(f"unknown scikit-image sample '{name}'")
        image = loader()
    image = np.asarray(image)
    if image.dtype == bool:
        image = image.astype(np.uint8) * 255
    if image.ndim == 3:
        image = cv2.cvtColor(image[..., :3].astype(np.uint8), cv2.COLOR_RGB2GRAY)
    return np.ascontiguousarray(image.astype(np.uint8))


def procedural_texture(rng: np.random.Generator, size_px: int) -> np.ndarray:
    """Multi-octave value noise overlaid with random filled shapes and lines: corner-rich."""
    import cv2

    image = np.zeros((size_px, size_px), np.float64)
    for octave in range(1, 6):
        cells = 2**octave + 1
        grid = rng.random((cells, cells))
        image += cv2.resize(grid, (size_px, size_px), interpolation=cv2.INTER_CUBIC) / octave
    image = 255.0 * (image - image.min()) / (np.ptp(image) + 1e-9)
    canvas = image.astype(np.uint8)
    for _ in range(int(rng.integers(20, 60))):
        colour = int(rng.integers(0, 256))
        kind = rng.integers(0, 4)
        centre = rng.integers(0, size_px, size=2)
        if kind == 0:
            pts = (centre + rng.normal(0, size_px / 12, size=(int(rng.integers(3, 7)), 2))).astype(np.int32)
            cv2.fillPoly(canvas, [pts], colour)
        elif kind == 1:
            cv2.circle(canvas, tuple(int(c) for c in centre), int(rng.integers(4, size_px // 10)), colour, -1)
        elif kind == 2:
            end = rng.integers(0, size_px, size=2)
            cv2.line(canvas, tuple(int(c) for c in centre), tuple(int(c) for c in end), colour,
                     int(rng.integers(1, 5)))
        else:
            w, h = rng.integers(6, size_px // 6, size=2)
            cv2.rectangle(canvas, tuple(int(c) for c in centre),
                          (int(centre[0] + w), int(centre[1] + h)), colour, -1)
    return cv2.GaussianBlur(canvas, (3, 3), 0.7)


def random_homography(rng: np.random.Generator, shape_hw: tuple[int, int], cfg: PatchDataConfig) -> np.ndarray:
    """Rotation and scale about the image centre, then a perspective jitter of the corners."""
    import cv2

    height, width = shape_hw
    centre = np.array([width / 2.0, height / 2.0])
    angle = np.radians(rng.uniform(-cfg.max_rotation_deg, cfg.max_rotation_deg))
    scale = np.exp(rng.uniform(-np.log(cfg.max_scale), np.log(cfg.max_scale)))
    rot = scale * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    src = np.array([[0, 0], [width, 0], [width, height], [0, height]], np.float64)
    dst = (src - centre) @ rot.T + centre
    dst += rng.normal(0.0, cfg.perspective * min(width, height), size=dst.shape)
    return cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32))


def photometric_change(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Gain, bias, gamma, optional blur and sensor noise."""
    import cv2

    x = image.astype(np.float64) / 255.0
    x = np.clip(x * rng.uniform(0.6, 1.4) + rng.uniform(-0.12, 0.12), 0.0, 1.0)
    x = x ** np.exp(rng.uniform(-0.35, 0.35))
    if rng.random() < 0.4:
        x = cv2.GaussianBlur(x, (0, 0), rng.uniform(0.4, 1.2))
    x = x * 255.0 + rng.normal(0.0, rng.uniform(0.0, 5.0), size=x.shape)
    return np.clip(x, 0, 255).astype(np.uint8)


def project(H: np.ndarray, points_xy: np.ndarray) -> np.ndarray:
    """Apply a homography to (N, 2) points."""
    homog = np.concatenate([points_xy, np.ones((len(points_xy), 1))], axis=1) @ H.T
    return homog[:, :2] / homog[:, 2:3]


def pairs_from_image(
    image: np.ndarray, rng: np.random.Generator, cfg: PatchDataConfig, views: int
) -> PatchPairs:
    """Pairs between an image and ``views`` random homographic, photometric views of it."""
    import cv2

    height, width = image.shape
    margin = int(np.ceil(cfg.support_px * 0.75))  # a rotated patch stays inside
    corners = detect_corners(image, cfg.corners_per_image, border_px=margin).astype(np.float64)
    if len(corners) == 0:
        return concat_pairs([])
    anchors, positives, ids = [], [], []
    for _ in range(views):
        H = random_homography(rng, (height, width), cfg)
        warped = cv2.warpPerspective(image, H, (width, height), flags=cv2.INTER_LINEAR)
        valid = cv2.warpPerspective(np.full_like(image, 255), H, (width, height), flags=cv2.INTER_NEAREST)
        valid = cv2.erode(valid, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8))
        projected = project(H, corners)
        xi, yi = np.rint(projected[:, 0]).astype(int), np.rint(projected[:, 1]).astype(int)
        inside = (xi >= 0) & (xi < width) & (yi >= 0) & (yi < height)
        keep = np.flatnonzero(inside)
        keep = keep[valid[yi[keep], xi[keep]] > 0]
        if keep.size == 0:
            continue
        source = image
        if cfg.photometric:
            source, warped = photometric_change(image, rng), photometric_change(warped, rng)
        angles = None
        if cfg.pair_rotation_prob > 0:
            turn = rng.random(keep.size) < cfg.pair_rotation_prob
            angles = np.where(turn, rng.uniform(-np.pi, np.pi, keep.size), 0.0)
        cut = dict(support_px=cfg.support_px, patch_px=cfg.patch_px, angles_rad=angles)
        a = extract_patches(source, corners[keep], **cut)
        p = extract_patches(warped, projected[keep], **cut)
        swap = rng.random(keep.size) < 0.5  # both images serve as anchor
        anchors.append(np.where(swap[:, None, None], p, a))
        positives.append(np.where(swap[:, None, None], a, p))
        ids.append(keep.astype(np.int64))
    if not ids:
        return concat_pairs([])
    return PatchPairs(np.concatenate(anchors), np.concatenate(positives), np.concatenate(ids))


def make_patch_pairs(
    cfg: PatchDataConfig, seed: int, *, images: Sequence[str] | None = None, textures: int | None = None
) -> PatchPairs:
    """Pairs from the named sample images and ``textures`` procedural textures."""
    children = np.random.SeedSequence(seed).spawn(2)
    rng_images, rng_textures = (np.random.default_rng(c) for c in children)
    parts = [
        pairs_from_image(sample_image(name), rng_images, cfg, cfg.views_per_image)
        for name in (cfg.images if images is None else images)
    ]
    for _ in range(cfg.textures if textures is None else textures):
        texture = procedural_texture(rng_textures, cfg.texture_size_px)
        parts.append(pairs_from_image(texture, rng_textures, cfg, cfg.views_per_image))
    return concat_pairs(parts)


def make_validation_pairs(cfg: PatchDataConfig, seed: int) -> PatchPairs:
    """Held-out pairs from images that training never sees (not evaluation sequences either)."""
    return make_patch_pairs(cfg, seed + 7919, images=VALIDATION_IMAGES, textures=0)


def unique_point_batches(
    point_ids: np.ndarray, batch_size: int, rng: np.random.Generator
) -> Iterator[np.ndarray]:
    """One epoch of index batches in random order, no point id twice in a batch.

    Pairs that would repeat a point in the current batch wait for a later one; the last,
    incomplete batch is dropped.
    """
    if batch_size < 2:
        raise DescriptorError(f"batch_size must be >= 2, got {batch_size}")
    order = rng.permutation(len(point_ids))
    pending: list[int] = []
    batch: list[int] = []
    seen: set[int] = set()
    for index in order.tolist():
        pending.append(index)
        retry = []
        for candidate in pending:
            pid = int(point_ids[candidate])
            if pid in seen:
                retry.append(candidate)
                continue
            batch.append(candidate)
            seen.add(pid)
            if len(batch) == batch_size:
                yield np.array(batch, dtype=np.int64)
                batch, seen = [], set()
        pending = retry
