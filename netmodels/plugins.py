"""Link models from outside netmodels: installed packages register them by entry point.

A package declares, in its ``pyproject.toml``::

    [project.entry-points."mrsim.links"]
    toy-radio = "my_package.link:PLUGIN"

where ``PLUGIN`` is a :class:`LinkPlugin`; a scenario then names the link ``plugin:toy-radio``
or ``plugin:toy-radio:ARGS`` (``ARGS`` is the plugin's own text, e.g. ``rate=256k;loss=0.05``).
A plugin link is the whole spec (it is not combined with other terms).

The plugin implements a *model*, plain arithmetic with no SimPy (:class:`LinkModel`): called in
send order with the send time and size of each message, it says when the message left the
transmit queue and when it arrived (or ``None``: lost). :class:`ModelLink` wraps it into the
netmodels ``Link`` protocol the simulator uses (``send``, ``send_message``, ``queue_bytes``,
``time_to_drain_s``, ``rate_bps``, ``stats``) and keeps its byte counters. A model must keep
the invariants every netmodels link keeps, which ``tests/netmodels/test_plugin_properties.py``
checks on every installed plugin:

* **bytes conserved**: every message is delivered or lost, exactly once; its wire bytes are at
  least its payload;
* **FIFO within a flow**: a message never arrives before one sent earlier; nothing leaves the
  queue before it was sent, nothing arrives before it left;
* **never faster than its rate**: over any window, the wire bytes delivered are at most
  ``rate_bps`` x window / 8 plus one message.

The first two are also checked at run time: a model that breaks them stops the run with one
line naming the plugin and its package.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from netmodels.errors import NetmodelsError, did_you_mean

GROUP = "mrsim.links"
PREFIX = "plugin:"
_EPS_S = 1e-9


@dataclass(frozen=True)
class Transmission:
    """What became of one message: when it left the transmit queue (its last bit on the wire),
    when it arrived (``None``: lost), and the bytes it took on the wire."""

    t_left_s: float
    t_delivered_s: float | None
    wire_bytes: int


class LinkModel(Protocol):
    rate_bps: float | None  # the most it ever carries (None: no limit)

    def transmit(self, t_send_s: float, size_bytes: int) -> Transmission:
        """Called once per message, in send order (``t_send_s`` never decreases)."""


@dataclass(frozen=True)
class LinkPlugin:
    """What an entry point of the ``mrsim.links`` group points at.

    ``factory(args, rng)`` builds a new :class:`LinkModel` from the text after
    ``plugin:NAME:`` (``''`` when none) and the link's own ``numpy.random.Generator``; bad
    ``args`` should raise ``ValueError`` with a message saying what is allowed. ``examples``
    are argument strings the property tests run the model with."""

    factory: Callable[[str, np.random.Generator], LinkModel]
    summary: str = ""
    examples: tuple[str, ...] = ("",)


@dataclass(frozen=True)
class PluginLinkSpec:
    """A parsed ``plugin:NAME[:ARGS]`` spec (what ``parse_link`` returns for one)."""

    name: str
    args: str
    package: str
    plugin: LinkPlugin = field(repr=False, compare=False)
    rate_bps: float | None = None
    # what the simulator asks of any link spec
    rendezvous_path = None
    trace_path = None
    pathloss = None
    has_contacts = False
    is_ideal = False

    def __str__(self) -> str:
        return f"{PREFIX}{self.name}" + (f":{self.args}" if self.args else "")

    def for_node(self, node: str) -> PluginLinkSpec:
        return self

    def to_dict(self) -> dict[str, Any]:
        return {"plugin": self.name, "args": self.args, "package": self.package,
                "rate_bps": self.rate_bps, "spec": str(self)}

    def label(self) -> str:
        return f"link plugin '{self.name}' ({self.package})"

    def build_model(self, rng: np.random.Generator) -> LinkModel:
        try:
            return self.plugin.factory(self.args, rng)
        except Exception as exc:  # noqa: BLE001 - the plugin's error, reported as one line
            raise NetmodelsError(f"{self.label()}: {type(exc).__name__}: {exc}".splitlines()[0]
                                 ) from None


# -- finding plugins -----------------------------------------------------------------------------


def find_plugins() -> tuple[dict[str, tuple[str, Callable[[], object]]], dict[str, str]]:
    """``name -> (package, load)`` of every ``mrsim.links`` entry point, and ``name -> problem``
    for names two packages declare (a package seen twice on ``sys.path`` counts once)."""
    from importlib.metadata import entry_points

    by_name: dict[str, dict[str, Callable[[], object]]] = {}
    for ep in entry_points(group=GROUP):
        dist = getattr(ep, "dist", None)
        package = f"{dist.name} {dist.version}" if dist is not None else "unknown package"
        by_name.setdefault(ep.name, {}).setdefault(package, ep.load)
    found, problems = {}, {}
    for name, loaders in by_name.items():
        if len(loaders) > 1:
            problems[name] = (f"link plugin '{name}' is declared twice, by "
                              f"{' and by '.join(loaders)}; uninstall one of them")
        else:
            found[name] = next(iter(loaders.items()))
    return found, problems


def load_plugin(name: str, package: str, load: Callable[[], object]) -> LinkPlugin:
    try:
        obj = load()
    except Exception as exc:  # noqa: BLE001 - a broken plugin is one line
        raise NetmodelsError(f"link plugin '{name}' ({package}): loading it raised "
                             f"{type(exc).__name__}: {exc}".splitlines()[0]) from None
    if not isinstance(obj, LinkPlugin):
        raise NetmodelsError(f"link plugin '{name}' ({package}): the entry point gives "
                             f"{type(obj).__name__}; expected a netmodels.plugins.LinkPlugin")
    return obj


def is_plugin_spec(text: object) -> bool:
    return isinstance(text, str) and text.strip().startswith(PREFIX)


def parse_plugin_link(text: str, plugins: Iterable[tuple[str, str, LinkPlugin]] | None = None
                      ) -> PluginLinkSpec:
    """``plugin:NAME[:ARGS]`` -> :class:`PluginLinkSpec`; the model is built once with a fixed
    seed so that bad arguments are found here, as one line. ``plugins`` (name, package,
    plugin) replaces the installed ones (tests)."""
    body = text.strip()[len(PREFIX):]
    name, _, args = body.partition(":")
    if plugins is not None:
        table = {n: (pkg, p) for n, pkg, p in plugins}
        problems: dict[str, str] = {}
    else:
        found, problems = find_plugins()
        table = {n: (pkg, load) for n, (pkg, load) in found.items()}
    if name in problems:
        raise NetmodelsError(problems[name])
    if name not in table:
        known = ", ".join(sorted(table)) or "(none installed)"
        raise NetmodelsError(f"link spec {text!r}: unknown link plugin '{name}'"
                             f"{did_you_mean(name, table)}; installed: {known}")
    package, plugin = table[name]
    if not isinstance(plugin, LinkPlugin):
        plugin = load_plugin(name, package, plugin)
    spec = PluginLinkSpec(name, args, package, plugin)
    model = spec.build_model(np.random.default_rng(0))
    rate = getattr(model, "rate_bps", None)
    if rate is not None and not (isinstance(rate, (int, float)) and rate > 0):
        raise NetmodelsError(f"{spec.label()}: rate_bps={rate!r}; expected a positive number "
                             f"or None (no limit)")
    return PluginLinkSpec(name, args, package, plugin, None if rate is None else float(rate))


# -- the Link protocol around a model --------------------------------------------------------------


class ModelLink:
    """A :class:`LinkModel` as one direction of a link in a SimPy world (the ``Link`` protocol:
    ``send``, ``send_message``, ``queue_bytes``, ``queue_packets``, ``time_to_drain_s``,
    ``rate_bps``, ``stats``)."""

    def __init__(self, env, spec: PluginLinkSpec, rng: np.random.Generator, name: str = ""):
        from netmodels.engine import MessageLog

        self.env = env
        self.spec = spec
        self.name = name
        self.model = spec.build_model(rng)
        self._log = MessageLog()
        self._queue: deque[tuple[float, int]] = deque()  # (t_left_s, wire_bytes) not yet left
        self._queue_t_s: list[float] = []
        self._queue_samples: list[int] = []
        self._last_send_s = -math.inf
        self._last_delivered_s = -math.inf

    def send(self, message_id: Any, size_bytes: int, payload: Any = None):
        """Offer a message now; the returned event's value is its ``Delivery``."""
        return self._send(message_id, size_bytes, payload, False)[0]

    def send_message(self, message_id: Any, size_bytes: int, payload: Any = None):
        """Like ``send``, also returning an event that fires when the message left the queue."""
        return self._send(message_id, size_bytes, payload, True)

    def _send(self, message_id, size_bytes, payload, want_left):
        from netmodels.engine import DELIVERED, LOST
        from netmodels.simlink import Delivery

        if not (isinstance(size_bytes, (int, np.integer)) and size_bytes >= 0):
            raise NetmodelsError(f"link {self.name!r}: size_bytes={size_bytes!r} must be a "
                                 f"whole number >= 0")
        size = int(size_bytes)
        now = self.env.now
        try:
            tr = self.model.transmit(now, size)
        except Exception as exc:  # noqa: BLE001 - the plugin's bug, reported as one line
            raise NetmodelsError(f"{self.spec.label()}: transmit raised "
                                 f"{type(exc).__name__}: {exc}".splitlines()[0]) from None
        self._check(tr, now, size)
        ok = tr.t_delivered_s is not None
        t_event = float(tr.t_delivered_s) if ok else float(tr.t_left_s)
        wire = int(tr.wire_bytes)
        self._log.data.extend((now, t_event, tr.t_left_s, DELIVERED if ok else LOST, size, 0,
                               wire, 0, wire if ok else 0, 0 if ok else wire, 0))
        self._queue.append((float(tr.t_left_s), wire))
        self._queue_t_s.append(now)
        self._queue_samples.append(self.queue_bytes)
        d = Delivery(message_id, ok, now, t_event if ok else None, t_event, float(tr.t_left_s),
                     size, wire, 0, "" if ok else "lost", payload)
        ev = self.env.timeout(max(t_event - now, 0.0), d)
        left = self.env.timeout(max(tr.t_left_s - now, 0.0)) if want_left else None
        return ev, left

    def _check(self, tr: Transmission, now: float, size: int) -> None:
        where = self.spec.label()
        if not isinstance(tr, Transmission):
            raise NetmodelsError(f"{where}: transmit returned {type(tr).__name__}, expected a "
                                 f"netmodels.plugins.Transmission")
        if not (tr.t_left_s >= now - _EPS_S and math.isfinite(tr.t_left_s)):
            raise NetmodelsError(f"{where}: a message sent at {now:.6f} s left the queue at "
                                 f"{tr.t_left_s} s, before it was sent")
        if tr.t_delivered_s is not None:
            if not tr.t_delivered_s >= tr.t_left_s - _EPS_S:
                raise NetmodelsError(f"{where}: a message arrived at {tr.t_delivered_s} s, "
                                     f"before it left the queue ({tr.t_left_s} s)")
            if tr.t_delivered_s < self._last_delivered_s - _EPS_S:
                raise NetmodelsError(f"{where}: a message arrived at {tr.t_delivered_s:.6f} s, "
                                     f"before one sent earlier ({self._last_delivered_s:.6f} s); "
                                     f"a link keeps FIFO order within a flow")
            self._last_delivered_s = float(tr.t_delivered_s)
        if int(tr.wire_bytes) < size:
            raise NetmodelsError(f"{where}: {tr.wire_bytes} wire bytes for a {size}-byte "
                                 f"message; the wire carries at least the payload")

    # -- state -------------------------------------------------------------------------------------

    def _drain(self) -> None:
        now = self.env.now
        while self._queue and self._queue[0][0] <= now + _EPS_S:
            self._queue.popleft()

    @property
    def queue_bytes(self) -> int:
        self._drain()
        return sum(w for _, w in self._queue)

    @property
    def queue_packets(self) -> int:
        self._drain()
        return len(self._queue)

    def time_to_drain_s(self) -> float:
        self._drain()
        return max(self._queue[-1][0] - self.env.now, 0.0) if self._queue else 0.0

    @property
    def rate_bps(self) -> float | None:
        return getattr(self.model, "rate_bps", None)

    @property
    def stats(self):
        from netmodels.simlink import stats_from_log

        return stats_from_log(self._log, self.env.now, self.queue_bytes, self._queue_t_s,
                              self._queue_samples)

    def __repr__(self) -> str:
        return f"ModelLink({self.name!r}, {self.spec})"


def replay_plugin(spec: PluginLinkSpec, sends, seed: int = 0, until: float | None = None):
    """Send ``(t_send_s, size_bytes)`` messages, in time order, through a :class:`ModelLink` of
    ``spec`` with ``default_rng(seed)``; run until ``until`` (default: the end). Returns the link
    and, per message, its delivery record (``None`` while undelivered)."""
    import simpy

    sends = [(float(t), n) for t, n in sends]
    if any(b[0] < a[0] for a, b in zip(sends, sends[1:])):
        raise NetmodelsError("sends must be in time order (t_send_s never decreasing)")
    env = simpy.Environment()
    link = ModelLink(env, spec, np.random.default_rng(seed), "replay")
    deliveries: list = [None] * len(sends)

    def record(ev) -> None:
        deliveries[ev.value.message_id] = ev.value

    def sender():
        for i, (t, size) in enumerate(sends):
            if t > env.now:
                yield env.timeout(t - env.now)
            link.send(i, size).callbacks.append(record)

    env.process(sender())
    env.run(until=until)
    return link, deliveries


def simulate_plugin_trace(spec: PluginLinkSpec, sends, seed: int = 0) -> list[float | None]:
    """``simulate_trace`` for a plugin link: per ``(t_send_s, size_bytes)``, in time order, the
    delivery time or ``None`` (lost), through :class:`ModelLink` with ``default_rng(seed)``."""
    _, deliveries = replay_plugin(spec, sends, seed)
    return [None if d is None else d.t_delivered_s for d in deliveries]


def make_link(env, spec, rng: np.random.Generator | None, name: str = ""):
    """The link of ``spec``: a netmodels ``Link``, or a plugin's :class:`ModelLink`."""
    if isinstance(spec, PluginLinkSpec):
        return ModelLink(env, spec, rng if rng is not None else np.random.default_rng(0), name)
    from netmodels.simlink import Link

    return Link(env, spec, rng, name)
