"""Link specs: the public front of the spec model and the spec grammar.

* ``netmodels.linkspec``: what a link is (``LinkSpec`` and its loss, ARQ and outage parts),
  validated on construction, with its canonical text (``str(spec)``).
* ``netmodels.grammar``: the spec strings (``128kbps,50ms,1%-loss``, presets by name); its
  docstring is the grammar's reference.
* ``netmodels.preset_table`` / ``netmodels.presets``: the presets, as data and as a registry.

``parse_link`` here is the one to call: it also accepts ``plugin:NAME[:ARGS]``, an installed
link-model plugin (``netmodels.plugins``), which the grammar itself does not know.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from netmodels import grammar
from netmodels.contact import ContactWindow
from netmodels.linkspec import (
    MIN_MTU_BYTES,
    ArqConfig,
    BernoulliLoss,
    GilbertElliottLoss,
    LinkSpec,
    Outage,
)

if TYPE_CHECKING:
    from netmodels.preset_table import PresetTable

__all__ = ["MIN_MTU_BYTES", "ArqConfig", "BernoulliLoss", "ContactWindow", "GilbertElliottLoss",
           "LinkSpec", "Outage", "parse_link"]


def parse_link(text: str, presets: PresetTable | None = None) -> LinkSpec:
    """Parse a link spec string (see ``netmodels.grammar``) into a validated ``LinkSpec``;
    ``plugin:NAME[:ARGS]`` gives the plugin's spec instead (see ``netmodels.plugins``)."""
    # --- issue 17 hook: ``plugin:NAME[:ARGS]`` is an installed link-model plugin ---
    if isinstance(text, str) and text.strip().startswith("plugin:"):
        from netmodels.plugins import parse_plugin_link

        return parse_plugin_link(text)
    # --- end of hook ---
    return grammar.parse_link(text, presets)
