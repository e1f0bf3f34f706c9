"""How the synthetic hall looks: named appearance presets (``world.appearance``).

Geometry never depends on the appearance (poses, depth, stereo and ground truth are exact in every
preset); only what the camera records does:

- ``easy``: the first synthetic hall (world v1): unique high-contrast glyph textures, light
  baked in from one direction, mild exposure drift, no blur, no lens distortion. Kept
  bit-identical so that stored studies keep their meaning.
- ``euroc`` (the default): calibrated against real EuRoC cam0 frames (``mrsim data realism``):
  machine-hall materials with large low-texture regions and repeated machines, ceiling lamps with
  distance falloff and a lighting state per sequence (MH_04/05 dark), auto-exposure with
  EuRoC's exposure and gain range, vignetting, motion blur from the true motion over the exposure
  time, EuRoC's radial-tangential distortion on the raw images, and shot + read noise.
- ``hard``: the same hall, darker, with stronger lighting differences between sequences (so
  between robots), longer exposures (more blur) and more noise.

Every number here is a camera or scene property with a unit, not a per-descriptor knob; the
``euroc`` values were set by comparing image statistics with real frames (never by looking at
which descriptor wins).
"""

from __future__ import annotations

from dataclasses import dataclass

from mrsim.errors import ConfigError, allowed_list, did_you_mean

# EuRoC cam0's radial-tangential coefficients (k1, k2, p1, p2), from its sensor.yaml
EUROC_CAM0_DISTORTION = (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05)
EUROC_CAM1_DISTORTION = (-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05)


@dataclass(frozen=True)
class Appearance:
    """One appearance preset. ``textures`` picks the material recipe ("glyph": world v1,
    "hall": machine-hall materials); the remaining fields describe light and camera."""

    name: str
    textures: str = "hall"
    # scene light: ceiling lamps (irradiance at 1 m below a lamp, arbitrary linear units),
    # the share of lamps that are on and how much their brightness varies between sequences
    lamp_level: float = 1.0
    ambient_level: float = 0.10  # indirect light, relative to one lamp at 3 m
    lamps_on_share: float = 0.85
    lamp_spread: float = 0.2  # relative brightness spread of the lamps between sequences
    dark_sequences: tuple[str, ...] = ("MH_04", "MH_05")  # recorded with the hall darker
    dark_level: float = 0.45
    # camera: auto-exposure aims the mean grey at target_grey_dn within these limits
    target_grey_dn: float = 145.0
    exposure_min_s: float = 0.0002
    exposure_max_s: float = 0.010
    gain_max: float = 4.0
    ae_time_constant_s: float = 0.25  # how quickly the auto-exposure follows the scene
    vignette_at_corner: float = 0.72  # relative brightness in the image corners
    motion_blur: bool = True
    distortion: bool = True
    optics_blur_px: float = 0.0  # extra point-spread function (Gaussian sigma; the canvas
    # resampling through the lens already softens as much as the real frames are soft)
    read_noise_dn: float = 0.8  # at gain 1; multiplies with the gain
    shot_noise_dn2_per_dn: float = 0.0065  # photon noise variance per grey level, at gain 1
    cam1_gain: float = 0.97  # the right camera is a little darker
    mip_bias: float = -1.0  # texture level choice: < 0 sharper (and aliasing, as a real sensor)

    @property
    def legacy(self) -> bool:
        """The ``easy`` world of v1, rendered by the original photometric path."""
        return self.textures == "glyph"


APPEARANCES: dict[str, Appearance] = {
    "easy": Appearance("easy", textures="glyph", motion_blur=False, distortion=False),
    "euroc": Appearance("euroc"),
    "hard": Appearance(
        "hard", lamp_level=0.55, ambient_level=0.06, lamps_on_share=0.65, lamp_spread=0.45,
        dark_level=0.3, target_grey_dn=100.0, exposure_max_s=0.018, gain_max=6.0,
        vignette_at_corner=0.62, read_noise_dn=1.3, shot_noise_dn2_per_dn=0.02,
    ),
}
DEFAULT_APPEARANCE = "euroc"
APPEARANCE_NAMES: tuple[str, ...] = tuple(APPEARANCES)


def get_appearance(name: str | Appearance, where: str = "world.appearance") -> Appearance:
    """The preset called ``name``; an unknown name is a one-line error with a suggestion."""
    if isinstance(name, Appearance):
        return name
    try:
        return APPEARANCES[str(name)]
    except KeyError:
        raise ConfigError(
            f"{where}: unknown appearance '{name}'{did_you_mean(name, APPEARANCES)}; "
            f"allowed: {allowed_list(APPEARANCES)}"
        ) from None
