"""Scene light for the machine-hall appearances: ceiling lamps with distance falloff, plus ambient.

The hall hangs a grid of downward lamps below its roof. A surface point ``P`` with normal ``n``
receives, from lamp ``i`` at ``L_i`` with intensity ``I_i``,

    E_i = I_i * max(0, n . (L_i - P) / r) * max(0, (L_i.z - P.z) / r) / r**2,   r = |L_i - P|

(Lambert's cosine at the surface, a cosine emission lobe pointing down, inverse-square falloff),
and every point gets an ambient term for the light bounced around the hall. There are no cast
shadows. A *lighting state* is the intensity of every lamp and the ambient level for one
recording: each sequence gets its own (the real MH_01..MH_05 were recorded at different times;
MH_04/05 are dark), drawn deterministically from the sequence name and the appearance.
Units are arbitrary and linear: 1.0 is the light of one lamp on the floor straight below it.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from mrsim.data.synth import layout
from mrsim.data.synth.appearance import Appearance

LAMP_SPACING_M = 5.0
LAMP_DROP_M = 0.8  # lamps hang this far below the roof


def lamp_positions() -> np.ndarray:
    """(L, 3) lamp positions: a grid under the roof, ``LAMP_SPACING_M`` apart."""
    (x0, y0, _), (x1, y1, z1) = layout.HALL_MIN_XYZ, layout.HALL_MAX_XYZ
    xs = np.arange(x0 + LAMP_SPACING_M / 2, x1, LAMP_SPACING_M)
    ys = np.arange(y0 + LAMP_SPACING_M / 2, y1, LAMP_SPACING_M)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z1 - LAMP_DROP_M)], axis=1)


@dataclass(frozen=True, eq=False)
class LightingState:
    """Lamp positions (L, 3), their intensities (L,) and the ambient level of one recording."""

    lamps_xyz: np.ndarray
    intensity: np.ndarray
    ambient: float

    def irradiance(self, points_xyz: np.ndarray, normals_xyz: np.ndarray) -> np.ndarray:
        """(N,) irradiance at world points with unit normals (both (N, 3))."""
        p = np.asarray(points_xyz, np.float32)
        n = np.asarray(normals_xyz, np.float32)
        on = self.intensity > 0
        out = np.full(len(p), self.ambient, np.float32)
        if not on.any() or not len(p):
            return out
        lamps, power = self.lamps_xyz[on].astype(np.float32), self.intensity[on]
        # towards each lamp, laid out (L, N) so that numpy's inner loops run along the points
        # (the same float32 operations in the same order as one (N, L) expression each)
        pc, nc = np.ascontiguousarray(p.T), np.ascontiguousarray(n.T)  # (3, N)
        d = [lamps[:, k, None] - pc[k] for k in range(3)]
        r2 = d[0] * d[0]
        r2 += d[1] * d[1]
        r2 += d[2] * d[2]
        cos_surface = d[0] * nc[0]
        cos_surface += d[1] * nc[1]
        cos_surface += d[2] * nc[2]
        np.maximum(cos_surface, 0.0, out=cos_surface)
        # (n.d / r) * (d_z / r) / r^2, scaled so that 1 m straight below a lamp gets its power
        np.maximum(d[2], 0.0, out=d[2])
        cos_surface *= d[2]
        r2 *= r2
        r2 += np.float32(1e-6)
        cos_surface /= r2
        cos_surface = np.ascontiguousarray(cos_surface.T)  # (N, L): the sum over lamps as before
        out += cos_surface @ power.astype(np.float32)
        return out


def lighting_state(sequence_name: str, appearance: Appearance) -> LightingState:
    """The deterministic lighting of recording ``sequence_name`` under ``appearance``."""
    lamps = lamp_positions()
    name_key = zlib.crc32(str(sequence_name).encode())
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([name_key, 0x119])))
    level = appearance.lamp_level
    if sequence_name in appearance.dark_sequences:
        level *= appearance.dark_level
    on = rng.random(len(lamps)) < appearance.lamps_on_share
    spread = np.exp(rng.normal(0.0, appearance.lamp_spread, len(lamps)))
    drop = float(layout.HALL_MAX_XYZ[2] - LAMP_DROP_M - layout.FLOOR_Z)
    # one lamp's power such that a lit floor straight below it gets 1.0 * level
    power = level * drop**2 * on * spread
    ambient = appearance.ambient_level * level * float(np.exp(rng.normal(0.0, 0.1)))
    return LightingState(lamps, power.astype(np.float32), ambient)
