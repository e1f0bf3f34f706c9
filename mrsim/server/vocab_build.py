"""Offline vocabulary training, and finding the vocabulary of a descriptor at run time.

Vocabularies are trained on images that are NOT the test sequences: the grey sample images
bundled with scikit-image (no download), each seen through random homographies, scale, blur,
contrast and noise, rendered at EuRoC's 752 x 480 and described at the simulator's own corners
(``descriptors.detect_corners``). Everything is drawn from one ``SeedSequence(settings.seed)``, so
a build is deterministic.

``load_vocabulary(name)`` looks for, in order: the file shipped in ``mrsim/server/vocab/``, the
one ``mrsim vocab build --descriptor NAME`` left in the cache (``$MRSIM_CACHE/vocab``), else it
raises a :class:`VocabularyError` that names the command to run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from mrsim.server.bow import Vocabulary, VocabularyError
# where vocabularies live and how a run finds one: mrsim.server.bow.loading (re-exported here)
from mrsim.server.bow.loading import (  # noqa: F401
    SHIPPED_DIR,
    cache_path,
    load_vocabulary,
    shipped_path,
    vocabulary_path,
    vocabulary_token,
)


# scikit-image's bundled sample images (shipped with the wheel; none is fetched). Chosen for
# texture and corners; synthetic-looking ones (checkerboard, phantom, logo) are left out.
SKIMAGE_IMAGES = (
    "astronaut", "brick", "camera", "cat", "cell", "chelsea", "clock", "coffee", "coins",
    "grass", "gravel", "hubble_deep_field", "immunohistochemistry", "moon", "page", "retina",
    "rocket", "text",
)


@dataclass(frozen=True)
class VocabBuildSettings:
    """How a vocabulary is trained; :func:`default_settings` built the shipped files."""

    descriptor: str
    branching: int = 8
    depth: int = 5
    views_per_image: int = 36
    corners_per_view: int = 650
    width_px: int = 752
    height_px: int = 480
    max_iter: int = 15
    seed: int = 7

    def __post_init__(self) -> None:
        for name in ("branching", "depth", "views_per_image", "corners_per_view", "max_iter"):
            if getattr(self, name) < 1:
                raise VocabularyError(f"vocabulary {name} must be >= 1, got {getattr(self, name)}")
        if self.branching < 2:
            raise VocabularyError(f"vocabulary branching must be >= 2, got {self.branching}")
        if self.depth > 8:
            raise VocabularyError(f"vocabulary depth must be within 1..8, got {self.depth}")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def default_settings(descriptor_name: str, registry=None) -> VocabBuildSettings:
    """The shipped vocabularies' settings: k=8, L=5 (32768 words at most) for binary
    descriptors; k=10, L=4 (10^4 words) for float ones, whose centres cost 16 times the
    bytes (the file stays near 2 MB). 36 random views of each sample image (648 views)."""
    import descriptors

    info = (registry or descriptors.default_registry()).info(descriptor_name)
    if info.binary:
        return VocabBuildSettings(descriptor_name, branching=8, depth=5)
    return VocabBuildSettings(descriptor_name, branching=10, depth=4)


# --------------------------------------------------------------------------------------------
# training images


def _grey_u8(image: np.ndarray) -> np.ndarray:
    from skimage.color import rgb2gray, rgba2rgb
    from skimage.util import img_as_ubyte

    if image.ndim == 3:
        image = rgb2gray(rgba2rgb(image) if image.shape[2] == 4 else image)
    return img_as_ubyte(image)


def _random_view(image: np.ndarray, size_wh: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """One synthetic camera view of ``image``: homography, blur, gain/offset and sensor noise."""
    import cv2

    w, h = size_wh
    src_h, src_w = image.shape
    # a crop of the source (zoom and position), rotated, with its corners jittered (perspective)
    scale = rng.uniform(0.45, 1.0) * min(src_w / w, src_h / h)
    angle = rng.uniform(-0.5, 0.5)
    c, s = np.cos(angle), np.sin(angle)
    half = 0.5 * scale * np.array([[-w, -h], [w, -h], [w, h], [-w, h]], dtype=np.float64)
    half = half @ np.array([[c, s], [-s, c]])
    half += rng.normal(0.0, 0.06 * scale * min(w, h), size=half.shape)
    centre = np.array([src_w, src_h]) * rng.uniform(0.35, 0.65, size=2)
    src = (centre + half).astype(np.float32)
    dst = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=np.float32)
    H = cv2.getPerspectiveTransform(src, dst)
    view = cv2.warpPerspective(image, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    sigma = rng.uniform(0.0, 1.2)
    out = view.astype(np.float32)
    if sigma > 0.3:
        out = cv2.GaussianBlur(out, (0, 0), sigma)
    out = out * rng.uniform(0.6, 1.3) + rng.uniform(-30.0, 30.0)
    out += rng.normal(0.0, rng.uniform(0.5, 3.0), size=out.shape)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def training_images(settings: VocabBuildSettings) -> Iterator[np.ndarray]:
    """The (H, W) uint8 training views, in a fixed order, all drawn from ``settings.seed``."""
    import skimage.data

    streams = np.random.SeedSequence(settings.seed).spawn(len(SKIMAGE_IMAGES))
    for name, stream in zip(SKIMAGE_IMAGES, streams):
        base = _grey_u8(getattr(skimage.data, name)())
        rng = np.random.default_rng(stream)
        for _ in range(settings.views_per_image):
            yield _random_view(base, (settings.width_px, settings.height_px), rng)


def training_descriptors(settings: VocabBuildSettings, registry=None) -> list[np.ndarray]:
    """Descriptors of every training view, one array per view."""
    import descriptors

    registry = registry or descriptors.default_registry()
    extractor = registry.make(settings.descriptor)
    out = []
    for image in training_images(settings):
        corners = descriptors.detect_corners(image, settings.corners_per_view)
        _, desc = extractor.compute(image, corners)
        if len(desc):
            out.append(desc)
    return out


def build_vocabulary(settings: VocabBuildSettings, registry=None) -> Vocabulary:
    """Train the vocabulary of ``settings.descriptor`` (deterministic for given settings)."""
    import descriptors

    registry = registry or descriptors.default_registry()
    info = registry.info(settings.descriptor)  # unknown names fail here, with did-you-mean
    per_view = training_descriptors(settings, registry)
    rng = np.random.default_rng(np.random.SeedSequence(settings.seed).spawn(len(SKIMAGE_IMAGES) + 1)[-1])
    vocab = Vocabulary.train(
        per_view,
        binary=info.binary,
        branching=settings.branching,
        depth=settings.depth,
        rng=rng,
        max_iter=settings.max_iter,
        info={
            "descriptor": settings.descriptor,
            "settings": settings.as_dict(),
            "training_set": "scikit-image sample images, random views: " + ",".join(SKIMAGE_IMAGES),
        },
    )
    return vocab
