"""The synthetic machine hall as renderable geometry: textured planar rectangles ("faces").

A face is a rectangle with a corner ``origin``, edge vectors ``u`` (along texture columns) and
``v`` (along texture rows), and an outward unit ``normal`` pointing into free space. Seen from
the front, ``u`` points right and ``v`` down, so labels read the right way round. Large surfaces
(floor, ceiling, walls) are split into tiles so that each gets its own texture resolution level
when rendered. Textures are generated once per world (about a second of work), kept in memory,
and stored in the content-addressed cache.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np

from mrsim.data.synth import layout
from mrsim.data.synth.layout import Box

# Sequences name the world in their ``origin`` ("synthetic:MH_01 (world v1, seed 0)"), which
# downstream caches (features) key on: bump it whenever the hall's appearance changes (layout,
# texture recipe, renderer).
WORLD_VERSION = "v1"  # the glyph world (appearance ``easy``)
HALL_WORLD_VERSION = "v2"  # the machine-hall materials (appearances ``euroc`` and ``hard``)
RECIPES = ("glyph", "hall", "hall-procedural")  # the last: no photographs (for training data)
WORLD_SEED = 1403636579  # one hall shared by every sequence, whatever the sequence's own seed
TEXEL_M = 0.012  # texture resolution on every surface
FLOOR_TILE_M = 2.5
CEILING_TILE_M = 5.0
WALL_PANEL_M = (5.0, 4.0)  # width, height
MIP_LEVELS = 6
_LIGHT_DIR = np.array([0.35, 0.55, 0.76])  # fixed lighting baked into the textures


@dataclass(frozen=True, eq=False)
class FaceSet:
    """(F, 3) arrays describing F textured rectangles, and each one's surface kind."""

    kinds: tuple[str, ...]
    origin_xyz: np.ndarray
    u_xyz: np.ndarray
    v_xyz: np.ndarray
    normal_xyz: np.ndarray

    def __len__(self) -> int:
        return len(self.kinds)

    @property
    def corners_xyz(self) -> np.ndarray:
        """(F, 4, 3): origin, origin+u, origin+u+v, origin+v."""
        o, u, v = self.origin_xyz, self.u_xyz, self.v_xyz
        return np.stack([o, o + u, o + u + v, o + v], axis=1)

    @property
    def size_m(self) -> np.ndarray:
        """(F, 2): width (along u) and height (along v) in metres."""
        return np.stack([np.linalg.norm(self.u_xyz, axis=1), np.linalg.norm(self.v_xyz, axis=1)], 1)


def _rect(center, normal, up, width_m, height_m):
    """(origin, u, v, normal) of a rectangle facing ``normal`` with ``up`` along its height."""
    n, up = np.asarray(normal, float), np.asarray(up, float)
    right = np.cross(-n, up)
    c = np.asarray(center, float)
    return c - right * width_m / 2 + up * height_m / 2, right * width_m, -up * height_m, n


def _tiles(lo, hi, step):
    edges = np.append(np.arange(lo, hi - 1e-6, step), hi)
    return list(itertools.pairwise(edges))


def _hall_faces():
    (x0, y0, z0), (x1, y1, z1) = layout.HALL_MIN_XYZ, layout.HALL_MAX_XYZ
    faces = []
    for kind, z, n, step in (("floor", z0, (0, 0, 1), FLOOR_TILE_M),
                             ("ceiling", z1, (0, 0, -1), CEILING_TILE_M)):
        for xa, xb in _tiles(x0, x1, step):
            for ya, yb in _tiles(y0, y1, step):
                c = ((xa + xb) / 2, (ya + yb) / 2, z)
                faces.append((kind, *_rect(c, n, (0, 1, 0), xb - xa, yb - ya)))
    walls = (  # (fixed coordinate axis, value, inward normal)
        (1, y0, (0, 1, 0)), (1, y1, (0, -1, 0)), (0, x0, (1, 0, 0)), (0, x1, (-1, 0, 0)),
    )
    for axis, value, n in walls:
        lo, hi = (x0, x1) if axis == 1 else (y0, y1)
        for a, b in _tiles(lo, hi, WALL_PANEL_M[0]):
            for za, zb in _tiles(z0, z1, WALL_PANEL_M[1]):
                c = [0.0, 0.0, (za + zb) / 2]
                c[axis], c[1 - axis] = value, (a + b) / 2
                faces.append(("wall", *_rect(c, n, (0, 0, 1), b - a, zb - za)))
    return faces


def _box_faces(box: Box):
    lo, hi = np.asarray(box.min_xyz), np.asarray(box.max_xyz)
    c, s = (lo + hi) / 2, hi - lo
    faces = []
    for axis in (0, 1):
        for sign in (-1, 1):
            n = np.zeros(3)
            n[axis] = sign
            fc = c.copy()
            fc[axis] += sign * s[axis] / 2
            faces.append((box.kind, *_rect(fc, n, (0, 0, 1), s[1 - axis], s[2])))
    faces.append((box.kind, *_rect(c + [0, 0, s[2] / 2], (0, 0, 1), (0, 1, 0), s[0], s[1])))
    return faces  # no bottom: every box stands on the floor or on another box


def build_faces(boxes: tuple[Box, ...]) -> FaceSet:
    faces = _hall_faces()
    for b in boxes:
        faces += _box_faces(b)
    kinds, o, u, v, n = zip(*faces)
    return FaceSet(tuple(kinds), np.array(o), np.array(u), np.array(v), np.array(n))


def texture_shape(faces: FaceSet) -> np.ndarray:
    """(F, 2) texture size (rows, columns) of every face at ``TEXEL_M``."""
    size = faces.size_m
    return np.maximum(np.ceil(size[:, ::-1] / TEXEL_M).astype(int), 4)


def generate_textures(faces: FaceSet, seed: int) -> list[np.ndarray]:
    """One unique uint8 texture per face, each from its own random stream (world v1: glyphs)."""
    from mrsim.data.synth.textures import make_texture

    shapes = texture_shape(faces)
    out = []
    for i, kind in enumerate(faces.kinds):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 0x7E7, i])))
        shade = 0.78 + 0.22 * float(faces.normal_xyz[i] @ _LIGHT_DIR)
        out.append(make_texture(kind, tuple(shapes[i]), rng, TEXEL_M, shade))
    return out


def face_owners(boxes: tuple[Box, ...]) -> list[tuple[int, int]]:
    """Per face of :func:`build_faces`: (box index, side) with sides 0-3 vertical and 4 the top;
    (-1, -1) for the hall's own floor, ceiling and wall tiles."""
    n_hall = len(_hall_faces())
    return [(-1, -1)] * n_hall + [(b, side) for b in range(len(boxes)) for side in range(5)]


def box_models(boxes: tuple[Box, ...], seed: int) -> list[int]:
    """Which model each box is (boxes of one model share their skin)."""
    from mrsim.data.synth.materials import MODELS_PER_KIND

    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 0x30D])))
    return [int(rng.integers(MODELS_PER_KIND.get(b.kind, 1))) for b in boxes]


def generate_albedo(faces: FaceSet, boxes: tuple[Box, ...], seed: int,
                    photos: bool = True) -> list[np.ndarray]:
    """Machine-hall albedo textures (the ``hall`` recipe): hall tiles each unique, boxes cropped
    from their model's skin at the floor (bottom-left) so that boxes of one model look alike.
    ``photos=False`` (recipe ``hall-procedural``) leaves out every photograph."""
    from mrsim.data.synth.materials import make_albedo, model_skin

    shapes = texture_shape(faces)
    models = box_models(boxes, seed)
    pool = None if photos else ()
    skins: dict = {}
    out = []
    for i, ((b, side), kind) in enumerate(zip(face_owners(boxes), faces.kinds)):
        h, w = (int(v) for v in shapes[i])
        if b < 0:
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 0xA1B, i])))
            out.append(make_albedo(kind, (h, w), rng, TEXEL_M, pool))
            continue
        key = (kind, models[b], side)
        if key not in skins:
            skins[key] = model_skin(kind, models[b], side, seed, TEXEL_M, pool)
        skin = skins[key]
        if skin.shape[0] < h or skin.shape[1] < w:
            skin = np.pad(skin, ((max(h - skin.shape[0], 0), 0), (0, max(w - skin.shape[1], 0))),
                          mode="wrap")
        out.append(np.ascontiguousarray(skin[:h, :w] if side == 4 else skin[-h:, :w]))
    return out


def mip_pyramid(texture: np.ndarray, levels: int = MIP_LEVELS) -> tuple[np.ndarray, ...]:
    import cv2

    pyr = [texture]
    while len(pyr) < levels and min(pyr[-1].shape) >= 16:
        pyr.append(cv2.pyrDown(pyr[-1]))
    return tuple(pyr)


class World:
    """The hall: its boxes, its faces and each face's texture pyramid (level 0 = ``TEXEL_M``)."""

    def __init__(self, seed: int, boxes: tuple[Box, ...], faces: FaceSet, textures,
                 recipe: str = "glyph"):
        self.seed = seed
        self.recipe = recipe
        self.version = WORLD_VERSION if recipe == "glyph" else HALL_WORLD_VERSION
        self.boxes = boxes
        self.faces = faces
        self.mips = [mip_pyramid(t) for t in textures]

    @property
    def key(self) -> dict:
        """What decides this world's appearance, for content-addressed caches."""
        return appearance_key(self.seed, len(self.faces), self.recipe)

    @property
    def texture_bytes(self) -> int:
        return sum(m.nbytes for pyr in self.mips for m in pyr)

    def clearance_m(self, points_xyz: np.ndarray) -> np.ndarray:
        """Distance of each point to the nearest box or wall (<= 0: inside a box or outside)."""
        return layout.box_clearance_m(points_xyz, self.boxes)


def appearance_key(seed: int, n_faces: int, recipe: str = "glyph") -> dict:
    """The world's identity for caches: version, seed, texture recipe and the libraries that
    draw it (their output may differ between versions). The ``glyph`` key is world v1's."""
    import cv2
    import PIL
    import skimage

    from mrsim.data.synth.textures import TEXTURE_VERSION

    key = {"world": WORLD_VERSION, "textures": TEXTURE_VERSION, "seed": seed,
           "texel_m": TEXEL_M, "faces": n_faces,
           "versions": [skimage.__version__, PIL.__version__, cv2.__version__, np.__version__]}
    if recipe != "glyph":
        from mrsim.data.synth.materials import MATERIALS_VERSION

        key.update(world=HALL_WORLD_VERSION, textures=f"{recipe}-{MATERIALS_VERSION}")
    return key


@functools.lru_cache(maxsize=4)
def build_world(seed: int = WORLD_SEED, recipe: str = "glyph") -> World:
    """The hall for ``seed`` (``WORLD_SEED`` is the one every sequence uses) with the textures
    of ``recipe`` ("glyph": world v1, the ``easy`` appearance; "hall": machine-hall albedo;
    "hall-procedural": the same materials without photographs, to render training data from);
    built once per process, its textures read from the cache when another process made them."""
    from mrsim.cache import ArrayCache

    if recipe not in RECIPES:
        raise ValueError(f"unknown texture recipe {recipe!r}; allowed: {', '.join(RECIPES)}")
    boxes = layout.hall_layout(seed)
    faces = build_faces(boxes)
    key = {"what": "textures", **appearance_key(seed, len(faces), recipe)}
    cache = ArrayCache("synth-world")
    shapes = texture_shape(faces)
    hit = cache.get(key)
    if hit is not None and hit["texels"].size == int(np.prod(shapes, axis=1).sum()):
        splits = np.cumsum(np.prod(shapes, axis=1))[:-1]
        textures = [t.reshape(s) for t, s in zip(np.split(hit["texels"], splits), shapes)]
    else:
        textures = (generate_textures(faces, seed) if recipe == "glyph"
                    else generate_albedo(faces, boxes, seed, photos=recipe == "hall"))
        cache.put(key, {"texels": np.concatenate([t.ravel() for t in textures])})
    return World(seed, boxes, faces, textures, recipe)
