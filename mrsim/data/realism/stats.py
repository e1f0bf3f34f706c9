"""Image statistics of grey uint8 frames: plain functions, one statistic each.

Per frame: :func:`laplacian_variance`, :func:`shi_tomasi_corners`, :func:`flat_fraction`,
:func:`intensity_summary`, :func:`corner_spread`. Per pair of frames: :func:`temporal_noise_dn`
(static pair), :func:`f_ransac_inliers` (BRIEF-256 mutual + ratio matches that survive a
fundamental-matrix RANSAC), :func:`median_flow_px`. Per run of frames: :func:`klt_survival`.

The definitions follow issue 11's table (the same camera and code for synthetic and real
frames): ``cv2.Laplacian(img, CV_64F).var()``, ``len(goodFeaturesToTrack(img, 3000, 0.01, 10))``,
Sobel 3x3 gradient magnitude < 10, and the simulator's own 650 Shi-Tomasi corners
(:func:`descriptors.detect_corners`) described by its ``brief256``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

N_CORNERS = 650  # the simulator's corners per keyframe
FLAT_GRADIENT_DN = 10.0
SATURATED_DN = 250
DARK_DN = 5
SPREAD_GRID = (8, 6)  # columns x rows
FB_ERROR_PX = 0.5  # forward-backward KLT check, as VINS-Mono's feature tracker
RANSAC_THRESHOLD_PX = 1.0
RANSAC_CONFIDENCE = 0.999
RATIO = 0.8


def _grey(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img)
    if img.ndim != 2 or img.dtype != np.uint8:
        raise ValueError(f"expected an (H, W) uint8 grey image, got shape {img.shape} "
                         f"dtype {img.dtype}")
    return np.ascontiguousarray(img)


def laplacian_variance(img: np.ndarray) -> float:
    """Variance of the 3x3 Laplacian (sharpness / texture energy), DN^2."""
    import cv2

    return float(cv2.Laplacian(_grey(img), cv2.CV_64F).var())


def shi_tomasi_corners(img: np.ndarray) -> int:
    """Number of Shi-Tomasi corners, ``goodFeaturesToTrack(img, 3000, 0.01, 10)``."""
    import cv2

    corners = cv2.goodFeaturesToTrack(_grey(img), 3000, 0.01, 10)
    return 0 if corners is None else len(corners)


def gradient_magnitude(img: np.ndarray) -> np.ndarray:
    """Sobel 3x3 gradient magnitude (float32, DN per pixel)."""
    import cv2

    img = np.asarray(img)
    depth = cv2.CV_32F
    return cv2.magnitude(cv2.Sobel(img, depth, 1, 0, ksize=3), cv2.Sobel(img, depth, 0, 1, ksize=3))


def flat_fraction(img: np.ndarray, threshold_dn: float = FLAT_GRADIENT_DN) -> float:
    """Share of pixels whose Sobel gradient magnitude is below ``threshold_dn``."""
    return float(np.mean(gradient_magnitude(_grey(img)) < threshold_dn))


@dataclass(frozen=True)
class IntensitySummary:
    """Grey-level distribution of one frame (DN) and its clipped tails (fractions)."""

    mean_dn: float
    p5_dn: float
    p50_dn: float
    p95_dn: float
    saturated_fraction: float  # >= SATURATED_DN
    dark_fraction: float  # <= DARK_DN


def intensity_histogram(img: np.ndarray) -> np.ndarray:
    """Counts of each grey level 0..255 (int64, 256)."""
    return np.bincount(_grey(img).ravel(), minlength=256).astype(np.int64)


def intensity_summary(img: np.ndarray) -> IntensitySummary:
    hist = intensity_histogram(img)
    n = hist.sum()
    cdf = np.cumsum(hist) / n
    levels = np.arange(256)

    def percentile(q: float) -> float:
        return float(np.searchsorted(cdf, q / 100.0))

    return IntensitySummary(
        mean_dn=float((hist * levels).sum() / n), p5_dn=percentile(5), p50_dn=percentile(50),
        p95_dn=percentile(95), saturated_fraction=float(hist[SATURATED_DN:].sum() / n),
        dark_fraction=float(hist[: DARK_DN + 1].sum() / n),
    )


def simulator_corners(img: np.ndarray, n: int = N_CORNERS) -> np.ndarray:
    """The simulator's keyframe corners: (K, 2) float32, K <= ``n``."""
    from descriptors import detect_corners

    return detect_corners(_grey(img), n)


def corner_spread(img: np.ndarray, grid: tuple[int, int] = SPREAD_GRID,
                  corners_xy: np.ndarray | None = None) -> float:
    """Fraction of a ``grid`` (columns, rows) of equal cells holding at least one of the
    simulator's corners (1.0: corners everywhere; small: clustered on a few objects)."""
    img = _grey(img)
    xy = simulator_corners(img) if corners_xy is None else np.asarray(corners_xy).reshape(-1, 2)
    cols, rows = grid
    h, w = img.shape
    if len(xy) == 0:
        return 0.0
    cx = np.clip((xy[:, 0] * cols / w).astype(int), 0, cols - 1)
    cy = np.clip((xy[:, 1] * rows / h).astype(int), 0, rows - 1)
    return float(len(np.unique(cy * cols + cx)) / (cols * rows))


@dataclass(frozen=True)
class Features:
    """Described keypoints of one frame: ``xy`` (K, 2) float32, ``desc`` (K, 32) uint8."""

    xy: np.ndarray
    desc: np.ndarray


@lru_cache(maxsize=1)
def _brief():
    from descriptors import default_registry

    return default_registry().make("brief256")


def describe(img: np.ndarray, n: int = N_CORNERS) -> Features:
    """The simulator's ``n`` corners described by BRIEF-256 (corners BRIEF cannot describe
    are left out)."""
    img = _grey(img)
    xy = simulator_corners(img, n)
    kept, desc = _brief().compute(img, xy)
    return Features(xy=xy[kept], desc=desc)


def f_ransac_inliers(a: Features, b: Features) -> int:
    """Mutual + ratio-0.8 BRIEF matches between two frames that are inliers of
    ``cv2.findFundamentalMat(FM_RANSAC, 1 px, 0.999)``; 0 with fewer than 8 matches."""
    import cv2
    from descriptors import match

    ia, ib, _ = match(a.desc, b.desc, binary=True, ratio=RATIO, mutual=True)
    if len(ia) < 8:
        return 0
    _, mask = cv2.findFundamentalMat(a.xy[ia], b.xy[ib], cv2.FM_RANSAC, RANSAC_THRESHOLD_PX,
                                     RANSAC_CONFIDENCE)
    return 0 if mask is None else int(mask.sum())


def temporal_noise_dn(a: np.ndarray, b: np.ndarray, *, threshold_dn: float = FLAT_GRADIENT_DN,
                      clip_sigma: float = 3.0) -> float:
    """Per-frame temporal noise (DN) from two frames of a static camera.

    Over pixels where the scene is flat (gradient magnitude of the pair's mean, Gaussian
    smoothed with sigma 1.5 px so that noise does not pick the pixels, below ``threshold_dn``),
    the standard deviation of ``a - b`` after iterative ``clip_sigma`` clipping about the median
    (robust to a few pixels that did change, unbiased by 8-bit quantisation, unlike the MAD
    which is 0 or 1 DN for integer differences), divided by sqrt(2). NaN when no pixel is flat.
    """
    import cv2

    a, b = _grey(a), _grey(b)
    if a.shape != b.shape:
        raise ValueError(f"frames differ in size: {a.shape} vs {b.shape}")
    mean = cv2.GaussianBlur(cv2.addWeighted(a, 0.5, b, 0.5, 0.0, dtype=cv2.CV_32F), (0, 0), 1.5)
    flat = gradient_magnitude(mean) < threshold_dn
    d = (a.astype(np.float32) - b.astype(np.float32))[flat]
    if d.size == 0:
        return float("nan")
    keep = np.ones(d.shape, dtype=bool)
    for _ in range(20):
        x = d[keep]
        new = np.abs(d - np.median(x)) <= clip_sigma * max(float(x.std()), 1e-6)
        if np.array_equal(new, keep):
            break
        keep = new
    return float(d[keep].std() / np.sqrt(2.0))


def _track(prev: np.ndarray, nxt: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pyramidal LK from ``prev`` to ``nxt`` (21 px window, 3 levels, as VINS-Mono) with a
    forward-backward check: new positions and a mask of the tracks that pass."""
    import cv2

    if len(xy) == 0:
        return xy.reshape(0, 2), np.zeros(0, dtype=bool)
    p0 = xy.reshape(-1, 1, 2).astype(np.float32)
    params = dict(winSize=(21, 21), maxLevel=3,
                  criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(prev, nxt, p0, None, **params)
    p0r, st2, _ = cv2.calcOpticalFlowPyrLK(nxt, prev, p1, None, **params)
    h, w = prev.shape
    p1 = p1.reshape(-1, 2)
    ok = (st1.ravel() == 1) & (st2.ravel() == 1)
    ok &= np.linalg.norm(p0r.reshape(-1, 2) - xy.reshape(-1, 2), axis=1) < FB_ERROR_PX
    ok &= (p1[:, 0] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] >= 0) & (p1[:, 1] <= h - 1)
    return p1, ok


def klt_survival(frames: list[np.ndarray], xy: np.ndarray | None = None) -> np.ndarray:
    """Fraction of the first frame's corners (default: the simulator's 650) still tracked
    after each step of frame-to-frame KLT with the forward-backward check.

    Returns (len(frames) - 1,) floats: entry ``g - 1`` is the survival after ``g`` frames.
    """
    frames = [_grey(f) for f in frames]
    xy = simulator_corners(frames[0]) if xy is None else np.asarray(xy, np.float32).reshape(-1, 2)
    n0 = len(xy)
    out = np.zeros(len(frames) - 1)
    for g in range(1, len(frames)):
        if n0 == 0 or len(xy) == 0:
            break
        xy, ok = _track(frames[g - 1], frames[g], xy)
        xy = xy[ok]
        out[g - 1] = len(xy) / n0
    return out


def median_flow_px(a: np.ndarray, b: np.ndarray) -> float:
    """Median image motion (px) of the simulator's corners from ``a`` to ``b`` (KLT,
    forward-backward checked); ``inf`` when nothing can be tracked (the frames differ wholly)."""
    a, b = _grey(a), _grey(b)
    xy = simulator_corners(a)
    p1, ok = _track(a, b, xy)
    if not ok.any():
        return float("inf")
    return float(np.median(np.linalg.norm(p1[ok] - xy[ok], axis=1)))
