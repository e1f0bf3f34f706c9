"""The ``mesh`` section of a scenario: the robot-to-robot radio of a decentralised team.

Every field stays out of the config hash at its default (``hash_omit_default``), so that a
centralised scenario keeps its id whether or not it mentions the section.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mrsim.errors import ConfigError, did_you_mean

ARCHITECTURES = ("centralised", "decentralised")
ON_ISOLATED = ("error", "alone")


def _f(default, **meta):
    meta.setdefault("hash_omit_default", True)
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class RadioSpec:
    """A static mesh radio: it relays, it does no SLAM (a node dropped in a tunnel)."""

    name: str
    xyz: tuple[float, ...] = field(default=(0.0, 0.0, 0.0))

    def validate(self, where: str) -> None:
        if len(self.xyz) != 3:
            raise ConfigError(f"{where}.xyz: {list(self.xyz)} must be three numbers (x, y, z "
                              f"in metres, world frame)")


@dataclass(frozen=True)
class MeshSpec:
    link: str = _f("2Mbps,2ms", doc="spec of every robot-to-robot link (each direction its "
                   "own); pathloss=PROFILE makes rate and loss follow the true distance")
    range_m: float | None = _f(5.0, gt=0.0, doc="two nodes can talk while their true "
                               "distance is at most this (null: the pathloss profile's range)")
    relays: tuple[str, ...] | None = _f(None, doc="nodes that forward others' traffic "
                                        "(robot or radio names); null: every node")
    radios: tuple[RadioSpec, ...] = _f((), doc="static relay radios {name, xyz}")
    update_s: float = _f(0.2, gt=0.0, doc="how often who-can-talk-to-whom is re-evaluated")
    gossip_s: float = _f(0.5, gt=0.0, doc="period of the hello beacons (summary vectors) "
                         "that start the exchange of globals and loops with neighbours")
    gossip_batch: int = _f(64, min=1, doc="items sent to one neighbour per hello, at most")
    queue_limit_bytes: int = _f(65536, min=1, doc="gossip waits while a link has this much "
                                "queued")
    optimise_period_s: float = _f(2.0, gt=0.0, doc="the component's optimiser re-optimises "
                                  "this often when its members or loops changed")
    on_isolated: str = _f("error", choices=ON_ISOLATED, doc="a robot that never comes in "
                          "range of another: error, or alone (one warning line; it works alone)")

    def validate(self, where: str) -> None:
        from netmodels import parse_link
        from netmodels.errors import NetmodelsError

        try:
            spec = parse_link(self.link)
        except NetmodelsError as exc:
            raise ConfigError(f"{where}.link: {exc}") from None
        if spec.has_contacts:
            raise ConfigError(f"{where}.link: contact windows (contact=, rendezvous=) are not "
                              f"allowed on the mesh: who can talk follows the true distance")
        if self.range_m is None and spec.pathloss is None:
            raise ConfigError(f"{where}.range_m: null needs a pathloss=PROFILE link (got "
                              f"{self.link!r}); give a range in metres")

    def effective_range_m(self) -> float:
        from netmodels import parse_link

        spec = parse_link(self.link)
        if spec.pathloss is None:
            return float(self.range_m)
        limit = spec.pathloss.range_m()
        return limit if self.range_m is None else min(float(self.range_m), limit)


def check_mesh_names(mesh: MeshSpec, robot_names: list[str]) -> None:
    """Radio names unique and not robots'; every relay a robot or a radio (one line each)."""
    radios = [r.name for r in mesh.radios]
    for i, name in enumerate(radios):
        if name in robot_names or radios.count(name) > 1:
            raise ConfigError(f"mesh.radios[{i}].name: {name!r} is already a robot or radio "
                              f"name")
    nodes = robot_names + radios
    for i, name in enumerate(mesh.relays or ()):
        if name not in nodes:
            raise ConfigError(f"mesh.relays[{i}]: {name!r} is not a robot or radio of the "
                              f"scenario{did_you_mean(name, nodes)}; nodes: {', '.join(nodes)}")
