"""The embedded default dataset: a synthetic EuRoC-format machine hall.

``make_sequence("MH_01", seed=0)`` returns a :class:`SyntheticSequence` (a
:class:`mrsim.data.types.Sequence`) flying a stand-in of the real MH_01 through a textured
25 x 20 x 8 m hall, rendered on demand. Modules: :mod:`.layout` (floor plan), :mod:`.world`
(faces and textures), :mod:`.textures` (world v1's glyphs), :mod:`.materials` (machine-hall
albedo), :mod:`.appearance` (the ``easy`` / ``euroc`` / ``hard`` presets), :mod:`.lighting`,
:mod:`.hall_camera` (exposure, blur, lens, sensor), :mod:`.render` (the rasteriser),
:mod:`.photometric` (world v1's camera effects),
:mod:`.trajectories` (the flights), :mod:`.imu`, :mod:`.cache` (frame cache) and
:mod:`.sequence`. Heavy imports (cv2, scipy) happen inside functions.
"""

from mrsim.data.synth.appearance import (
    APPEARANCE_NAMES, APPEARANCES, DEFAULT_APPEARANCE, Appearance, get_appearance,
)
from mrsim.data.synth.sequence import KNOWN_SEQUENCES, SyntheticSequence, make_sequence

__all__ = [
    "APPEARANCES", "APPEARANCE_NAMES", "Appearance", "DEFAULT_APPEARANCE", "KNOWN_SEQUENCES",
    "SyntheticSequence", "get_appearance", "make_sequence",
]
