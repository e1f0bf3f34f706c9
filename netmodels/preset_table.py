"""Link presets as data: named spec texts with what they model and where their numbers come from.

``PresetTable`` maps names (and aliases) to ``Preset`` rows, with "did you mean" errors; it parses
nothing. The grammar (``netmodels.grammar``) resolves a preset name through a table into the
preset's terms; ``netmodels.presets.PresetRegistry`` is a table that also checks each text when
it is registered and gives parsed ``LinkSpec`` values.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache

from netmodels.errors import NetmodelsError, did_you_mean


@dataclass(frozen=True)
class Preset:
    name: str
    spec_text: str
    description: str
    source: str
    aliases: tuple[str, ...] = ()


class PresetTable:
    """Preset name -> ``Preset``. Duplicate names are an error; aliases point at a name."""

    def __init__(self) -> None:
        self._presets: dict[str, Preset] = {}
        self._aliases: dict[str, str] = {}
        self._frozen = False

    def check_addable(self, preset: Preset) -> None:
        """Raise if ``preset`` cannot be added: a read-only table, or a name already taken."""
        if self._frozen:
            raise NetmodelsError(f"preset {preset.name!r}: this registry is read-only; build "
                                 f"your own with default_presets() or PresetRegistry()")
        for n in (preset.name, *preset.aliases):
            if n in self:
                raise NetmodelsError(f"preset {n!r} is already registered")

    def add(self, preset: Preset) -> None:
        """Add a row as it is (``PresetRegistry`` checks its text first)."""
        self.check_addable(preset)
        self._presets[preset.name] = preset
        self._aliases.update({a: preset.name for a in preset.aliases})

    def freeze(self) -> PresetTable:
        self._frozen = True
        return self

    def canonical(self, name: str) -> str:
        if name in self._presets:
            return name
        if name in self._aliases:
            return self._aliases[name]
        raise NetmodelsError(f"preset {name!r}: unknown{did_you_mean(name, self.names())}; "
                             f"presets: {', '.join(self.names())}")

    def info(self, name: str) -> Preset:
        return self._presets[self.canonical(name)]

    def names(self, *, aliases: bool = True) -> list[str]:
        return sorted(self._presets) + (sorted(self._aliases) if aliases else [])

    def aliases_of(self, name: str) -> list[str]:
        return sorted(a for a, n in self._aliases.items() if n == name)

    def __contains__(self, name: object) -> bool:
        return name in self._presets or name in self._aliases

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._presets))

    def __len__(self) -> int:
        return len(self._presets)


# Each built-in preset cites where its numbers come from; where a number is a modelling choice
# rather than a measurement, the source says so. Rates are what an application gets, not the PHY
# rate. Latencies are one-way.
BUILTIN_PRESETS: tuple[Preset, ...] = (
    Preset(
        "wifi-good", "20Mbps,2ms,1ms-jitter:normal,0.1%-loss,queue=1000pkts",
        "802.11n/ac close to the access point",
        "Pei et al., 'WiFi can be the weakest link of round trip network latency in the wild', "
        "IEEE INFOCOM 2016: WiFi hop latency of a few ms in the median with a long tail; 20 Mbit/s "
        "application throughput is a modest share of an 802.11n 2x2 PHY (up to 144 Mbit/s at "
        "20 MHz, IEEE 802.11-2020 clause 19); 0.1 % residual loss after MAC retries and Linux's "
        "default 1000-packet txqueuelen are modelling choices.",
        aliases=("wifi",),
    ),
    Preset(
        "wifi-edge", "3Mbps,5ms,10ms-jitter:pareto,ge-loss:p=1%:r=20%:bad-loss=50%:good-loss=1%,"
        "queue=1000pkts",
        "802.11 at the edge of coverage: lowest OFDM rate, bursty loss",
        "6 Mbit/s is the lowest 802.11a/g OFDM PHY rate (IEEE 802.11-2020 Table 17-4), halved for "
        "MAC overhead; the standard's receiver sensitivity is defined at 10 % PER, so near the "
        "edge loss is bursty: the Gilbert-Elliott parameters (Bad runs of 5 packets on average, "
        "3.3 % long-run loss) "
        "are a modelling choice in the range reported by Aguayo et al., 'Link-level measurements "
        "from an 802.11b mesh network', SIGCOMM 2004 (many links with 5-50 % loss).",
    ),
    Preset(
        "lte", "5.6Mbps,35ms,10ms-jitter:normal,0.1%-loss,queue=1000pkts",
        "4G LTE uplink",
        "Huang et al., 'A close examination of performance and power characteristics of 4G LTE "
        "networks', ACM MobiSys 2012: median LTE uplink 5.64 Mbit/s and RTT 69.5 ms (one way "
        "~35 ms); jitter and residual loss (HARQ/RLC hide most radio loss) are modelling choices.",
    ),
    Preset(
        "satellite", "492kbps,280ms,10ms-jitter:normal,0.5%-loss,queue=1000pkts",
        "geostationary satellite terminal (Inmarsat BGAN class)",
        "Inmarsat BGAN: standard IP up to 492 kbit/s (Inmarsat BGAN service description); one-way "
        "delay of a GEO hop is at least 2 x 35,786 km / c = 239 ms, ~280 ms with ground segment "
        "and processing; jitter and 0.5 % loss are modelling choices.",
    ),
    Preset(
        "mesh-radio-128k", "128kbps,20ms,10ms-jitter,2%-loss,mtu=256,queue=64KB",
        "low-rate mesh radio hop (e.g. underground / subterranean robot deployments)",
        "Digi XBee-PRO 900HP datasheet: 200 kbit/s RF data rate and a 256-byte maximum payload "
        "(hence mtu=256); 128 kbit/s is a round application rate after framing and acks (a "
        "modelling choice), as are the 20 ms hop latency and 2 % residual loss.",
    ),
    Preset(
        "ethernet", "1Gbps,0.1ms,queue=1000pkts",
        "wired gigabit Ethernet (for comparisons)",
        "IEEE 802.3ab 1000BASE-T line rate; 0.1 ms one-way is a typical LAN switch path; "
        "1000 packets is Linux's default txqueuelen.",
    ),
)


@cache
def builtin_table() -> PresetTable:
    """The built-in presets, read-only (the rows above; ``netmodels.presets.presets`` is the same
    rows in a checked registry)."""
    table = PresetTable()
    for preset in BUILTIN_PRESETS:
        table.add(preset)
    return table.freeze()
