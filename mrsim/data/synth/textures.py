"""Procedural grey textures for the hall's surfaces: one unique texture per face.

Every texture is drawn from its own random stream, so no two surfaces share a pattern (a repeated
planar texture would create geometrically consistent false loop closures). Ingredients: value
noise at several scales, painted lines, panels, stains, scratches, text-like labels, and crops of
scikit-image's bundled sample photographs, rotated, scaled and blended (nothing is downloaded).
Textures are float32 in [0, 1] until :func:`make_texture` quantises them.
"""

from __future__ import annotations

import functools
import os
import string

import numpy as np

# bundled with scikit-image (its data folder), read from disk directly: no network fetcher
SAMPLE_IMAGE_FILES = (
    "astronaut.png", "brick.png", "camera.png", "cell.png", "chelsea.png", "clock_motion.png",
    "coffee.png", "coins.png", "grass.png", "gravel.png", "hubble_deep_field.jpg", "ihc.png",
    "logo.png", "moon.png", "motorcycle_left.png", "page.png", "retina.jpg", "rocket.jpg",
    "text.png", "color.png",
)
TEXTURE_VERSION = 2  # bump when the texture recipes change, so cached textures are not reused
_LABEL_CHARS = string.ascii_uppercase + string.digits + "-/#."


@functools.lru_cache(maxsize=1)
def sample_images() -> tuple[np.ndarray, ...]:
    """The scikit-image sample photographs that exist locally, as grey float32 in [0, 1].

    Read with Pillow (scikit-image's own reader), which, unlike OpenCV's libpng, does not
    print warnings about the colour profile of one of them."""
    import skimage
    from PIL import Image

    folder = os.path.join(os.path.dirname(skimage.__file__), "data")
    images = []
    for name in SAMPLE_IMAGE_FILES:
        try:
            with Image.open(os.path.join(folder, name)) as img:
                grey = np.asarray(img.convert("L"), dtype=np.float32) / 255.0
        except OSError:
            continue
        if min(grey.shape) >= 64:
            images.append(grey)
    return tuple(images)


def pyramid_noise(shape_hw, rng: np.random.Generator, amplitudes: dict[int, float]) -> np.ndarray:
    """Zero-mean multi-scale noise: at each pyramid level ``L`` (features about ``2**L`` texels
    across) a uniform random field of amplitude ``amplitudes[L]``, upsampled level by level with
    ``cv2.pyrUp`` (about 1.3 full-size passes for all scales together)."""
    import cv2

    sizes = [tuple(int(v) for v in shape_hw)]
    top = max(amplitudes)
    while len(sizes) <= top:
        h, w = sizes[-1]
        sizes.append(((h + 1) // 2, (w + 1) // 2))
    field = None
    for level in range(top, -1, -1):
        h, w = sizes[level]
        if field is not None:
            field = cv2.pyrUp(field, dstsize=(w, h))
        amp = amplitudes.get(level, 0.0)
        if amp:
            layer = (rng.random((h, w), dtype=np.float32) - 0.5) * np.float32(amp)
            field = layer if field is None else field + layer
        elif field is None:
            field = np.zeros((h, w), np.float32)
    return field


def _grey(rng, lo=0.0, hi=1.0) -> float:
    return float(rng.uniform(lo, hi))


def _label(rng, n_lo=2, n_hi=8) -> str:
    return "".join(rng.choice(list(_LABEL_CHARS), size=int(rng.integers(n_lo, n_hi + 1))))


def draw_text(img, rng, count: int, height_px_range) -> None:
    """Text-like marks: random labels in random fonts, sizes and greys, upright or turned."""
    import cv2

    h, w = img.shape
    fonts = (cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_COMPLEX,
             cv2.FONT_HERSHEY_TRIPLEX, cv2.FONT_HERSHEY_PLAIN)
    for _ in range(count):
        text, font = _label(rng), fonts[int(rng.integers(len(fonts)))]
        text_h = rng.uniform(*height_px_range)
        scale = text_h / 22.0
        thick = max(1, round(text_h / rng.uniform(6, 14)))
        (tw, th), base = cv2.getTextSize(text, font, scale, thick)
        mask = np.zeros((th + base + 2 * thick, tw + 2 * thick), np.uint8)
        cv2.putText(mask, text, (thick, th + thick), font, scale, 255, thick, cv2.LINE_AA)
        mask = np.rot90(mask, int(rng.integers(4)) if rng.random() < 0.3 else 0)
        mh, mw = mask.shape
        x = int(rng.integers(-mw // 2, max(1, w - mw // 2)))
        y = int(rng.integers(-mh // 2, max(1, h - mh // 2)))
        x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + mw, w), min(y + mh, h)
        if x1 <= x0 or y1 <= y0:
            continue
        a = mask[y0 - y : y1 - y, x0 - x : x1 - x].astype(np.float32) * np.float32(1 / 255)
        roi = img[y0:y1, x0:x1]
        roi += a * (np.float32(_grey(rng)) - roi)


def draw_panels(img, rng, count: int, size_px_range, filled_prob=0.5) -> None:
    """Rectangular panels: outlined and/or filled, with screw dots in the corners."""
    import cv2

    h, w = img.shape
    for _ in range(count):
        pw, ph = rng.uniform(*size_px_range, size=2)
        x, y = rng.uniform(-pw / 2, w), rng.uniform(-ph / 2, h)
        p0, p1 = (int(x), int(y)), (int(x + pw), int(y + ph))
        if rng.random() < filled_prob:
            cv2.rectangle(img, p0, p1, _grey(rng, 0.1, 0.9), -1)
        cv2.rectangle(img, p0, p1, _grey(rng, 0.0, 0.4), int(rng.integers(1, 4)), cv2.LINE_AA)
        r = max(1, int(min(pw, ph) * 0.04))
        for cx, cy in ((p0[0] + 2 * r, p0[1] + 2 * r), (p1[0] - 2 * r, p1[1] - 2 * r)):
            cv2.circle(img, (cx, cy), r, _grey(rng, 0.0, 1.0), -1, cv2.LINE_AA)


def draw_lines(img, rng, count: int, width_px_range, length_px_range) -> None:
    import cv2

    h, w = img.shape
    for _ in range(count):
        x, y = rng.uniform(0, w), rng.uniform(0, h)
        ang, length = rng.uniform(0, np.pi), rng.uniform(*length_px_range)
        dx, dy = np.cos(ang) * length / 2, np.sin(ang) * length / 2
        cv2.line(img, (int(x - dx), int(y - dy)), (int(x + dx), int(y + dy)), _grey(rng),
                 max(1, int(rng.uniform(*width_px_range))), cv2.LINE_AA)


def draw_blobs(img, rng, count: int, radius_px_range) -> None:
    import cv2

    h, w = img.shape
    for _ in range(count):
        c = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
        axes = tuple(int(a) for a in rng.uniform(*radius_px_range, size=2))
        cv2.ellipse(img, c, axes, rng.uniform(0, 180), 0, 360, _grey(rng), -1, cv2.LINE_AA)


def draw_stripes(img, rng, x0, y0, x1, y1, period_px) -> None:
    """Diagonal warning stripes filling a rectangle."""
    import cv2

    h, w = img.shape
    x0, y0 = max(0, int(x0)), max(0, int(y0))
    x1, y1 = min(w, int(x1)), min(h, int(y1))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return
    ph, pw = y1 - y0, x1 - x0
    patch = np.full((ph, pw), _grey(rng, 0.7, 1.0), np.float32)
    dark, step = _grey(rng, 0.0, 0.25), max(2, int(period_px))
    for s in range(-ph, pw, step):
        pts = np.array([[s, ph], [s + step // 2, ph], [s + step // 2 + ph, 0], [s + ph, 0]])
        cv2.fillConvexPoly(patch, pts.astype(np.int32), dark, cv2.LINE_AA)
    img[y0:y1, x0:x1] = patch


def blend_sample(img, rng, alpha_range, scale_range, box=None, samples=None) -> None:
    """Blend a rotated, scaled crop of a sample photograph (from ``samples``, default
    :func:`sample_images`) into ``img`` (or into ``box``)."""
    import cv2

    samples = sample_images() if samples is None else samples
    if not samples:
        return
    src = samples[int(rng.integers(len(samples)))]
    h, w = img.shape
    x0, y0, x1, y1 = box if box is not None else (0, 0, w, h)
    x0, y0, x1, y1 = max(0, int(x0)), max(0, int(y0)), min(w, int(x1)), min(h, int(y1))
    if x1 - x0 < 4 or y1 - y0 < 4:
        return
    scale = rng.uniform(*scale_range)
    angle = rng.uniform(-180, 180) if box is None else rng.choice([0.0, rng.uniform(-8, 8)])
    sh, sw = src.shape
    centre = (rng.uniform(0.3, 0.7) * sw, rng.uniform(0.3, 0.7) * sh)
    M = cv2.getRotationMatrix2D(centre, float(angle), float(scale))
    M[:, 2] += ((x1 - x0) / 2 - centre[0], (y1 - y0) / 2 - centre[1])
    patch = cv2.warpAffine(src, M, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REFLECT)
    if rng.random() < 0.5:
        patch = 1.0 - patch
    a = np.float32(rng.uniform(*alpha_range))
    roi = img[y0:y1, x0:x1]
    roi *= 1.0 - a
    roi += a * patch


def _floor(img, rng, px_per_m):
    h, w = img.shape
    area = h * w / px_per_m**2
    draw_blobs(img, rng, int(area * 0.8), (0.1 * px_per_m, 0.6 * px_per_m))
    if rng.random() < 0.6:
        blend_sample(img, rng, (0.25, 0.5), (0.8, 2.5))
    draw_lines(img, rng, int(area * 3), (1, 3), (0.1 * px_per_m, 1.2 * px_per_m))
    for _ in range(int(rng.integers(0, 3))):  # painted lane lines
        y = rng.uniform(0, h)
        cv2_line(img, (0, y), (w, y + rng.uniform(-0.2, 0.2) * h), _grey(rng, 0.8, 1.0),
                 0.1 * px_per_m)
    draw_text(img, rng, int(area * 0.5), (0.1 * px_per_m, 0.5 * px_per_m))
    draw_panels(img, rng, int(area * 0.3), (0.2 * px_per_m, 1.0 * px_per_m), 0.3)


def _ceiling(img, rng, px_per_m):
    h, w = img.shape
    area = h * w / px_per_m**2
    step = rng.uniform(0.8, 1.6) * px_per_m
    offset = rng.uniform(0, step)
    for y in np.arange(offset, h, step):  # beams
        cv2_line(img, (0, y), (w, y), _grey(rng, 0.0, 0.3), rng.uniform(0.06, 0.2) * px_per_m)
    draw_panels(img, rng, int(area * 0.4), (0.3 * px_per_m, 1.2 * px_per_m), 0.6)
    draw_lines(img, rng, int(area * 1.5), (1, 4), (0.2 * px_per_m, 2.0 * px_per_m))
    draw_text(img, rng, int(area * 0.3), (0.1 * px_per_m, 0.4 * px_per_m))


def _wall(img, rng, px_per_m):
    h, w = img.shape
    area = h * w / px_per_m**2
    if rng.random() < 0.5:  # corrugated cladding
        step = rng.uniform(0.08, 0.25) * px_per_m
        ramp = (np.arange(w, dtype=np.float32) % step) / step
        img += np.float32(rng.uniform(0.1, 0.25)) * (ramp[None, :] - 0.5)
    if rng.random() < 0.5:
        blend_sample(img, rng, (0.3, 0.6), (1.0, 3.0))
    draw_panels(img, rng, int(area * 0.5), (0.3 * px_per_m, 1.5 * px_per_m), 0.5)
    for _ in range(int(area * 0.12) + 1):  # posters and signs
        pw, ph = rng.uniform(0.4, 1.6) * px_per_m, rng.uniform(0.4, 1.2) * px_per_m
        x, y = rng.uniform(0, w - pw), rng.uniform(0, h - ph)
        blend_sample(img, rng, (0.8, 1.0), (0.5, 2.0), box=(x, y, x + pw, y + ph))
    for _ in range(int(rng.integers(0, 3))):  # pipes
        y = rng.uniform(0, h)
        cv2_line(img, (0, y), (w, y), _grey(rng), rng.uniform(0.05, 0.25) * px_per_m)
    draw_text(img, rng, int(area * 0.6), (0.08 * px_per_m, 0.5 * px_per_m))
    draw_lines(img, rng, int(area * 1.5), (1, 3), (0.1 * px_per_m, 1.0 * px_per_m))


def _machine(img, rng, px_per_m):
    import cv2

    h, w = img.shape
    area = h * w / px_per_m**2
    draw_panels(img, rng, int(area * 2.5) + 2, (0.15 * px_per_m, 0.9 * px_per_m), 0.6)
    if rng.random() < 0.4:
        sw, sh = rng.uniform(0.3, 1.0) * w, rng.uniform(0.05, 0.2) * h
        x, y = rng.uniform(0, w - sw), rng.uniform(0, h - sh)
        draw_stripes(img, rng, x, y, x + sw, y + sh, rng.uniform(0.08, 0.2) * px_per_m)
    if rng.random() < 0.5:
        blend_sample(img, rng, (0.2, 0.45), (0.6, 2.0))
    for _ in range(int(area * 1.5) + 1):  # labels
        pw, ph = rng.uniform(0.1, 0.5) * px_per_m, rng.uniform(0.06, 0.3) * px_per_m
        x, y = rng.uniform(0, max(1, w - pw)), rng.uniform(0, max(1, h - ph))
        cv2.rectangle(img, (int(x), int(y)), (int(x + pw), int(y + ph)), _grey(rng), -1)
    draw_text(img, rng, int(area * 3) + 2, (0.04 * px_per_m, 0.3 * px_per_m))
    draw_blobs(img, rng, int(area * 2), (0.01 * px_per_m, 0.06 * px_per_m))
    draw_lines(img, rng, int(area * 3), (1, 3), (0.05 * px_per_m, 0.6 * px_per_m))


def _shelf(img, rng, px_per_m):
    import cv2

    h, w = img.shape
    levels = np.sort(rng.uniform(0.35, 0.7, size=8).cumsum() * px_per_m)
    y_prev = 0
    for y in levels:
        if y >= h:
            break
        x = 0.0
        while x < w:  # boxes standing on the shelf
            bw, bh = rng.uniform(0.15, 0.8) * px_per_m, rng.uniform(0.3, 0.9) * (y - y_prev)
            cv2.rectangle(img, (int(x), int(y - bh)), (int(x + bw), int(y)), _grey(rng), -1)
            cv2.rectangle(img, (int(x), int(y - bh)), (int(x + bw), int(y)), _grey(rng, 0, 0.3), 1)
            draw_text(img[int(max(0, y - bh)):int(y), int(x):int(x + bw)], rng, 1,
                      (0.03 * px_per_m, 0.1 * px_per_m))
            x += bw + rng.uniform(0.0, 0.2) * px_per_m
        cv2_line(img, (0, y), (w, y), _grey(rng, 0.0, 0.25), 0.06 * px_per_m)
        y_prev = y
    for x in (0, w - 1):  # uprights
        cv2_line(img, (x, 0), (x, h), _grey(rng, 0.0, 0.25), 0.08 * px_per_m)


def _pillar(img, rng, px_per_m):
    h, w = img.shape
    area = h * w / px_per_m**2
    draw_blobs(img, rng, int(area * 2), (0.02 * px_per_m, 0.2 * px_per_m))
    draw_text(img, rng, int(area * 2) + 1, (0.05 * px_per_m, 0.3 * px_per_m))
    y = rng.uniform(0.2, 0.5) * h
    draw_stripes(img, rng, 0, y, w, y + 0.4 * px_per_m, 0.12 * px_per_m)
    draw_lines(img, rng, int(area * 3), (1, 2), (0.05 * px_per_m, 0.4 * px_per_m))


def cv2_line(img, p0, p1, grey, width_px) -> None:
    import cv2

    cv2.line(img, (int(p0[0]), int(p0[1])), (int(p1[0]), int(p1[1])), float(grey),
             max(1, round(width_px)), cv2.LINE_AA)


_PAINTERS = {
    "floor": _floor, "ceiling": _ceiling, "wall": _wall, "machine": _machine,
    "cabinet": _machine, "platform": _machine, "shelf": _shelf, "pillar": _pillar,
}
SURFACE_KINDS = tuple(_PAINTERS)


def make_texture(kind: str, shape_hw: tuple[int, int], rng: np.random.Generator,
                 texel_m: float, shade: float = 1.0) -> np.ndarray:
    """A unique uint8 texture of ``shape_hw`` texels (``texel_m`` metres each) for a surface of
    ``kind`` (one of ``SURFACE_KINDS``), darkened by ``shade`` (its fixed lighting)."""
    px_per_m = 1.0 / texel_m
    base = _grey(rng, 0.3, 0.7)
    # features from ~2 m (level 7 at 1.2 cm texels) down to a few centimetres
    amps = rng.uniform(0.6, 1.0, size=7) * np.array([0.2, 0.25, 0.28, 0.3, 0.3, 0.36, 0.32])
    img = base + pyramid_noise(shape_hw, rng, {lvl: float(a) for lvl, a in zip(range(1, 8), amps)})
    _PAINTERS[kind](img, rng, px_per_m)
    img += pyramid_noise(shape_hw, rng, {0: 0.1, 2: 0.15})  # grime and grain
    lo, hi = np.percentile(img[:: 4, :: 4], (1, 99))
    gain = rng.uniform(170, 225) * shade / max(hi - lo, 1e-3)
    out = (img - lo) * gain + rng.uniform(12, 30)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)
