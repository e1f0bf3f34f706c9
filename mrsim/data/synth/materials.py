"""Machine-hall materials (the ``hall`` texture recipe of the ``euroc`` and ``hard`` worlds).

Textures here are *albedo* (reflectance in [0, 1], stored as uint8): light is added at render time
(:mod:`mrsim.data.synth.lighting`). They imitate what a real machine hall shows a camera: large
low-texture regions (painted cladding, concrete floor, dark ceiling) whose variation is mostly
low-frequency (multi-octave noise with a natural, roughly 1/f amplitude spectrum), a few strong
structures (panel seams, vents, pipes, racks, warning stripes, a rare label) and **repeated
objects**: every machine, cabinet, rack or pillar is one of a few *models*, and all boxes of one
model share the same skin, anchored at the floor, so two machines of the same model look the same
from the same side (perceptual aliasing for place recognition).

Photographic detail comes only from the images in :data:`WORLD_IMAGE_FILES` (scikit-image's
bundled garage scene), which no vocabulary or descriptor of the project is trained on
(``mrsim/server/vocab_build.py`` and ``descriptors`` use other images); a test keeps the sets
disjoint. A hall made to *train* descriptors on (recipe ``hall-procedural``, with its own layout
seed) uses no photograph at all.
"""

from __future__ import annotations

import functools
import os

import numpy as np

from mrsim.data.synth.textures import blend_sample, cv2_line, draw_text, pyramid_noise

MATERIALS_VERSION = 2  # bump when a recipe changes, so cached textures are not reused
WORLD_IMAGE_FILES = ("motorcycle_left.png", "motorcycle_right.png")
MODELS_PER_KIND = {"machine": 5, "cabinet": 3, "shelf": 2, "pillar": 1, "platform": 1}
MODEL_SKIN_M = (5.0, 8.0)  # largest face a model skin covers: width, height (metres)


@functools.lru_cache(maxsize=1)
def world_photos() -> tuple[np.ndarray, ...]:
    """The photographs allowed to texture the world, grey float32 in [0, 1]."""
    import skimage
    from PIL import Image

    folder = os.path.join(os.path.dirname(skimage.__file__), "data")
    out = []
    for name in WORLD_IMAGE_FILES:
        try:
            with Image.open(os.path.join(folder, name)) as img:
                out.append(np.asarray(img.convert("L"), dtype=np.float32) / 255.0)
        except OSError:
            continue
    return tuple(out)


GRAIN = 0.05  # surface grain (albedo units per octave below ~10 cm), from real-frame statistics


def _streaks(shape_hw, rng, amp: float, stretch: int = 12) -> np.ndarray:
    """Directional fine texture (brushed metal, trowelled concrete, fabric): noise stretched
    ``stretch`` times along one texture axis. It gives gradients but few corners (one
    dominant gradient direction), as real surface grain does."""
    import cv2

    h, w = (int(v) for v in shape_hw)
    along_rows = rng.random() < 0.5
    small = (h, max(w // stretch, 2)) if along_rows else (max(h // stretch, 2), w)
    field = pyramid_noise(small, rng, {0: 1.0, 1: 0.6})
    return cv2.resize(field, (w, h), interpolation=cv2.INTER_LINEAR) * np.float32(amp)


def _mottle(shape_hw, rng, coarse: float, fine: float) -> np.ndarray:
    """Zero-mean noise with a roughly 1/f spectrum: ``coarse`` per octave from ~10 cm to
    ~3 m, and below that a directional grain (``fine`` times :data:`GRAIN`)."""
    amps = {lvl: 2.0 * coarse * rng.uniform(0.7, 1.0) for lvl in range(3, 9)}
    amps[0] = 0.25 * fine * GRAIN / 0.01
    return pyramid_noise(shape_hw, rng, amps) + _streaks(shape_hw, rng, fine * GRAIN / 0.01)


def _rect(img, p0, p1, grey, thickness=-1) -> None:
    import cv2

    cv2.rectangle(img, (int(p0[0]), int(p0[1])), (int(p1[0]), int(p1[1])), float(grey),
                  int(thickness), cv2.LINE_AA if thickness > 0 else cv2.LINE_8)


def _soft_blobs(img, rng, count, radius_px_range, depth_range) -> None:
    """Stains: blurred ellipses a little darker (or lighter) than their surroundings."""
    import cv2

    if count <= 0:
        return
    h, w = img.shape
    layer = np.zeros((h, w), np.float32)
    for _ in range(count):
        c = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
        axes = tuple(int(a) for a in rng.uniform(*radius_px_range, size=2))
        cv2.ellipse(layer, c, axes, rng.uniform(0, 180), 0, 360, rng.uniform(*depth_range), -1)
    sigma = max(1.0, radius_px_range[0] * 0.5)
    img += cv2.GaussianBlur(layer, (0, 0), sigma)


def _floor(img, rng, px_per_m, photos=()) -> None:
    h, w = img.shape
    area = h * w / px_per_m**2
    img += _mottle((h, w), rng, 0.025, 0.007)
    _soft_blobs(img, rng, int(area * 0.3), (0.2 * px_per_m, 0.9 * px_per_m), (-0.2, 0.06))
    joint = float(np.mean(img)) - 0.1  # expansion joints at the tile edges, faint
    cv2_line(img, (0, 1), (w, 1), joint, 0.01 * px_per_m)
    cv2_line(img, (1, 0), (1, h), joint, 0.01 * px_per_m)
    if rng.random() < 0.25:  # a painted lane line
        y = rng.uniform(0.2, 0.8) * h
        cv2_line(img, (0, y), (w, y), 0.78, 0.1 * px_per_m)


def _wall(img, rng, px_per_m, photos=()) -> None:
    h, w = img.shape
    img += _mottle((h, w), rng, 0.02, 0.006)
    period = rng.uniform(0.15, 0.3) * px_per_m  # corrugated cladding, low contrast
    ramp = np.sin(2 * np.pi * np.arange(w, dtype=np.float32) / period)
    img += np.float32(rng.uniform(0.015, 0.035)) * ramp[None, :]
    for x in np.arange(rng.uniform(0, px_per_m), w, rng.uniform(1.5, 2.5) * px_per_m):
        cv2_line(img, (x, 0), (x, h), float(np.mean(img)) - 0.2, 2)  # panel seams
    dado = h - rng.uniform(1.0, 1.4) * px_per_m  # darker painted band at the bottom
    if dado > 0:
        img[int(dado):] -= np.float32(rng.uniform(0.12, 0.22))
        cv2_line(img, (0, dado), (w, dado), 0.2, 0.02 * px_per_m)
    if rng.random() < 0.35:  # a pipe: a shaded cylinder along the wall
        y, r = rng.uniform(0.1, 0.6) * h, rng.uniform(0.04, 0.1) * px_per_m
        y0, y1 = max(int(y - r), 0), min(int(y + r), h)
        if y1 > y0:
            t = (np.arange(y0, y1, dtype=np.float32) - y) / r
            img[y0:y1] = (rng.uniform(0.3, 0.6) * (1.0 - 0.5 * t**2))[:, None]
    if rng.random() < 0.25:  # a door or a service hatch
        dw, dh = rng.uniform(0.9, 2.0) * px_per_m, rng.uniform(1.9, 2.4) * px_per_m
        x = rng.uniform(0, max(1.0, w - dw))
        _rect(img, (x, h - dh), (x + dw, h), rng.uniform(0.25, 0.45))
        _rect(img, (x, h - dh), (x + dw, h), 0.12, max(1, int(0.03 * px_per_m)))
    if rng.random() < 0.2:  # a safety sign
        s = rng.uniform(0.25, 0.5) * px_per_m
        x, y = rng.uniform(0, max(1.0, w - s)), rng.uniform(0.3, 0.6) * h
        _rect(img, (x, y), (x + s, y + s * 0.7), 0.9)
        draw_text(img[int(y):int(y + s * 0.7), int(x):int(x + s)], rng, 1, (0.2 * s, 0.35 * s))


def _ceiling(img, rng, px_per_m, photos=()) -> None:
    h, w = img.shape
    img += _mottle((h, w), rng, 0.015, 0.005)
    step = rng.uniform(1.5, 2.5) * px_per_m
    for y in np.arange(rng.uniform(0, step), h, step):  # roof beams
        cv2_line(img, (0, y), (w, y), 0.08, rng.uniform(0.1, 0.25) * px_per_m)


def _panelled(img, rng, px_per_m, panel_m, seam_grey) -> list[tuple[float, float, float, float]]:
    """Metal panels with seams and a slight albedo change per panel; returns the panels."""
    h, w = img.shape
    pw, ph = panel_m[0] * px_per_m, panel_m[1] * px_per_m
    panels = []
    for x in np.arange(0, w, pw):
        for y in np.arange(h, 0, -ph):  # from the floor up: the skin is anchored at the floor
            img[max(int(y - ph), 0):int(y), int(x):int(x + pw)] += np.float32(rng.normal(0, 0.06))
            _rect(img, (x, y - ph), (x + pw, y), seam_grey, 1)
            panels.append((x, y - ph, x + pw, y))
    return panels


def _machine(img, rng, px_per_m, photos=()) -> None:
    import cv2

    h, w = img.shape
    img += _mottle((h, w), rng, 0.02, 0.008)
    panels = _panelled(img, rng, px_per_m, rng.uniform(0.8, 2.0, size=2), 0.05)
    for x0, y0, x1, y1 in panels:
        r = max(1, int(0.008 * px_per_m))
        if rng.random() < 0.2:  # bolts in the panel corners
            for cx, cy in ((x0 + 3 * r, y0 + 3 * r), (x1 - 3 * r, y0 + 3 * r)):
                cv2.circle(img, (int(cx), int(cy)), r, 0.15, -1, cv2.LINE_AA)
        if rng.random() < 0.1:  # a vent grille
            gx0, gy0 = x0 + 0.2 * (x1 - x0), y0 + 0.3 * (y1 - y0)
            gx1, gy1 = x1 - 0.2 * (x1 - x0), y0 + 0.6 * (y1 - y0)
            for y in np.arange(gy0, gy1, 0.025 * px_per_m):
                cv2_line(img, (gx0, y), (gx1, y), 0.08, 0.008 * px_per_m)
    if rng.random() < 0.6:  # a control panel with buttons and one label
        cw, ch = rng.uniform(0.3, 0.6) * px_per_m, rng.uniform(0.2, 0.4) * px_per_m
        x, y = rng.uniform(0, max(1.0, w - cw)), h - rng.uniform(1.0, 1.5) * px_per_m
        if y > 0:
            _rect(img, (x, y), (x + cw, y + ch), 0.18)
            for _ in range(int(rng.integers(2, 6))):
                cx, cy = x + rng.uniform(0.1, 0.9) * cw, y + rng.uniform(0.5, 0.9) * ch
                cv2.circle(img, (int(cx), int(cy)), max(1, int(0.015 * px_per_m)),
                           float(rng.uniform(0.5, 0.95)), -1, cv2.LINE_AA)
            draw_text(img[int(y):int(y + 0.4 * ch), int(x):int(x + cw)], rng, 1,
                      (0.15 * ch, 0.3 * ch))
    if rng.random() < 0.4:  # warning stripes along the base
        y0 = h - 0.15 * px_per_m
        step = 0.1 * px_per_m
        for s in np.arange(-step, w, 2 * step):
            pts = np.array([[s, h], [s + step, h], [s + 2 * step, y0], [s + step, y0]])
            cv2.fillConvexPoly(img, pts.astype(np.int32), 0.12, cv2.LINE_AA)
    if photos and rng.random() < 0.5:  # machinery detail from the garage photographs
        blend_sample(img, rng, (0.15, 0.3), (0.4, 1.0), samples=photos)


def _cabinet(img, rng, px_per_m, photos=()) -> None:
    h, w = img.shape
    img += _mottle((h, w), rng, 0.012, 0.005)
    doors = max(1, int(round(w / (rng.uniform(0.5, 0.8) * px_per_m))))
    dw = w / doors
    top = h - rng.uniform(1.8, 2.1) * px_per_m
    for k in range(doors):
        x0, x1 = k * dw + 0.02 * px_per_m, (k + 1) * dw - 0.02 * px_per_m
        _rect(img, (x0, top), (x1, h - 0.1 * px_per_m), 0.2, 1)
        hx = x1 - 0.06 * px_per_m if k % 2 == 0 else x0 + 0.06 * px_per_m
        cv2_line(img, (hx, top + 0.8 * px_per_m), (hx, top + 1.0 * px_per_m), 0.1,
                 0.02 * px_per_m)
        if rng.random() < 0.5:  # ventilation slots low on the door
            for y in np.arange(h - 0.5 * px_per_m, h - 0.25 * px_per_m, 0.03 * px_per_m):
                cv2_line(img, (x0 + 0.1 * dw, y), (x1 - 0.1 * dw, y), 0.15, 0.01 * px_per_m)
    if rng.random() < 0.5:
        draw_text(img[max(int(top), 0):int(top + 0.3 * px_per_m), :], rng, 1,
                  (0.04 * px_per_m, 0.08 * px_per_m))


def _shelf(img, rng, px_per_m, photos=()) -> None:
    h, w = img.shape
    img += _mottle((h, w), rng, 0.015, 0.006)
    levels = h - np.cumsum(rng.uniform(0.5, 0.8, size=10)) * px_per_m
    box_grey = rng.uniform(0.45, 0.6)
    for y in levels:
        if y <= 0:
            break
        x = 0.0
        while x < w:  # cardboard boxes: all of one model look alike
            bw, bh = rng.choice([0.6, 0.9]) * px_per_m, rng.choice([0.35, 0.45]) * px_per_m
            _rect(img, (x, y - bh), (x + bw, y), box_grey + rng.normal(0, 0.02))
            cv2_line(img, (x + bw / 2, y - bh), (x + bw / 2, y), box_grey - 0.1,
                     0.03 * px_per_m)  # tape
            x += bw + 0.03 * px_per_m
        cv2_line(img, (0, y), (w, y), 0.25, 0.08 * px_per_m)  # the rack's beam
    for x in np.arange(0, w, 1.8 * px_per_m):  # uprights
        cv2_line(img, (x, 0), (x, h), 0.2, 0.08 * px_per_m)


def _pillar(img, rng, px_per_m, photos=()) -> None:
    import cv2

    h, w = img.shape
    img += _mottle((h, w), rng, 0.02, 0.008)
    y0, y1 = h - 1.2 * px_per_m, h - 0.4 * px_per_m  # a painted warning band
    step = 0.12 * px_per_m
    _rect(img, (0, y0), (w, y1), 0.8)
    for s in np.arange(-(y1 - y0), w, 2 * step):
        pts = np.array([[s, y1], [s + step, y1], [s + step + (y1 - y0), y0], [s + (y1 - y0), y0]])
        cv2.fillConvexPoly(img, pts.astype(np.int32), 0.12, cv2.LINE_AA)


def _platform(img, rng, px_per_m, photos=()) -> None:
    img += _mottle(img.shape, rng, 0.02, 0.01)


_RECIPES = {
    "floor": (_floor, (0.38, 0.5)), "wall": (_wall, (0.5, 0.68)),
    "ceiling": (_ceiling, (0.18, 0.28)), "machine": (_machine, (0.1, 0.4)),
    "cabinet": (_cabinet, (0.65, 0.85)), "shelf": (_shelf, (0.3, 0.45)),
    "pillar": (_pillar, (0.45, 0.6)), "platform": (_platform, (0.3, 0.5)),
}
MATERIAL_KINDS = tuple(_RECIPES)


def make_albedo(kind: str, shape_hw: tuple[int, int], rng: np.random.Generator,
                texel_m: float, photos: tuple[np.ndarray, ...] | None = None) -> np.ndarray:
    """A uint8 albedo texture (255 = white) of ``shape_hw`` texels for a surface of ``kind``;
    ``photos`` lends photographic detail (default :func:`world_photos`; ``()``: none)."""
    painter, base_range = _RECIPES[kind]
    img = np.full(shape_hw, rng.uniform(*base_range), np.float32)
    painter(img, rng, 1.0 / texel_m, world_photos() if photos is None else photos)
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


def model_skin(kind: str, model: int, side: int, seed: int, texel_m: float,
               photos: tuple[np.ndarray, ...] | None = None) -> np.ndarray:
    """The albedo of side ``side`` (0-3 vertical, 4 top) of model ``model`` of ``kind``, large
    enough for any face of that kind; faces crop it from its bottom-left corner (the floor)."""
    shape = (int(np.ceil(MODEL_SKIN_M[1] / texel_m)), int(np.ceil(MODEL_SKIN_M[0] / texel_m)))
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        [seed, 0x5C1, MATERIAL_KINDS.index(kind), model, side])))
    return make_albedo(kind, shape, rng, texel_m, photos)
