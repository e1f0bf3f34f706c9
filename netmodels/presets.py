"""Named link presets: a registry object with "did you mean" errors.

``presets`` is the read-only default registry; ``default_presets()`` builds a fresh copy, and tests
build their own ``PresetRegistry`` rather than touching the default one. The presets themselves
are data (``netmodels.preset_table.BUILTIN_PRESETS``: spec text, description, source); a registry
checks each text with the grammar when it is registered and parses it on ``get``.
"""

from __future__ import annotations

from netmodels.grammar import parse_link, preset_spec
from netmodels.linkspec import LinkSpec
from netmodels.preset_table import BUILTIN_PRESETS, Preset, PresetTable

__all__ = ["Preset", "PresetRegistry", "default_presets", "presets"]


class PresetRegistry(PresetTable):
    """Preset name -> link spec text. Duplicate names are an error; aliases point at a name."""

    def register(self, name: str, spec_text: str, description: str = "", source: str = "",
                 aliases: tuple[str, ...] = ()) -> None:
        self.add(Preset(name, spec_text, description, source, tuple(aliases)))

    def add(self, preset: Preset) -> None:
        """Add ``preset`` once its text parses (it may build on presets added before it)."""
        self.check_addable(preset)
        parse_link(preset.spec_text, presets=self)
        super().add(preset)

    def get(self, name: str) -> LinkSpec:
        """The preset's parsed ``LinkSpec``."""
        return preset_spec(name, self)


def default_presets() -> PresetRegistry:
    """A fresh registry holding the built-in presets (each one cites where its numbers come from;
    where a number is a modelling choice rather than a measurement, the source says so)."""
    reg = PresetRegistry()
    for preset in BUILTIN_PRESETS:
        reg.add(preset)
    return reg.freeze()


presets = default_presets()
