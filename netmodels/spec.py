"""``LinkSpec``: what a link is, parsed once from a spec string such as ``128kbps,50ms,1%-loss``.

Grammar: comma-joined terms, in any order, each at most once (``outage=`` may repeat):

=============================================  =================================================
``128kbps`` ``1.5Mbps`` ``64KBps`` ``unlimited``  rate (``rate=`` also accepted); b = bit, B = byte
``50ms`` (``latency=50ms``, ``delay=50ms``)     one-way propagation delay
``10ms-jitter[:uniform|normal|pareto][:corr=25%]``  jitter (netem's default: uniform +-10 ms)
``1%-loss`` (``loss=0.01``)                     independent (Bernoulli) packet loss
``ge-loss:p=1%:r=30%[:bad-loss=1][:good-loss=0]``  Gilbert-Elliott loss (netem ``gemodel``;
                                                ``1-h`` / ``1-k`` are accepted aliases; r
                                                defaults to 1 - p as in netem)
``queue=64KB`` ``queue=100pkts`` ``queue=unlimited``  drop-tail transmit-queue limit
``mtu=1500`` ``overhead=42B``                   packet size limit; per-packet header bytes
``reliable[:retries=8][:rto-min=200ms][:rto-init=1s][:rto-max=60s]``  ARQ, in-order delivery
``trace=FILE``                                  Mahimahi capacity trace instead of a rate
``outage=10s..12s``                             the link is down in [10 s, 12 s)
``reorder``                                     let jitter reorder packets
``pathloss=wifi-80211g[:exponent=3.5]``         distance-dependent rate and loss
``contact=10s..40s``                            up only in its contact windows (repeatable)
``rendezvous=FILE[:node=NAME]``                 contact windows of NAME from a file of
                                                ``node,t_start_s,t_end_s`` rows
                                                (``LinkSpec.for_node`` picks the node)
a preset name (``lte``, ``wifi``, ...)           the preset's terms; other terms override them
=============================================  =================================================
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field, fields, replace
from itertools import pairwise
from typing import TYPE_CHECKING, Any

from netmodels import units
from netmodels.contact import (
    ContactWindow,
    check_windows,
    down_intervals,
    load_contact_file,
    merge_intervals,
)
from netmodels.errors import NetmodelsError, did_you_mean
from netmodels.maths import JITTER_DISTS, ge_stationary_loss, payload_per_packet_bytes
from netmodels.pathloss import PARAMETERS as PATHLOSS_PARAMETERS
from netmodels.pathloss import PROFILES as PATHLOSS_PROFILES
from netmodels.pathloss import PathLossModel, pathloss_profile

if TYPE_CHECKING:
    from netmodels.presets import PresetRegistry

MIN_MTU_BYTES = 68  # the IPv4 minimum MTU (RFC 791)


def _check_probability(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
        raise NetmodelsError(f"{owner}: {name}={value!r} must lie in [0, 1]")


@dataclass(frozen=True)
class BernoulliLoss:
    """Each packet is lost independently with probability ``p``."""

    p: float = 0.0

    def __post_init__(self) -> None:
        _check_probability("loss", "p", self.p)

    @property
    def stationary_loss(self) -> float:
        return self.p


@dataclass(frozen=True)
class GilbertElliottLoss:
    """netem's ``gemodel p r 1-h 1-k``: Good -> Bad with ``p``, Bad -> Good with ``r`` (per
    packet); ``bad_loss`` (1-h) and ``good_loss`` (1-k) are the loss probabilities in each state."""

    p: float
    r: float
    bad_loss: float = 1.0
    good_loss: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            _check_probability("ge-loss", f.name.replace("_", "-"), getattr(self, f.name))

    @property
    def stationary_loss(self) -> float:
        return ge_stationary_loss(self.p, self.r, self.bad_loss, self.good_loss)


@dataclass(frozen=True)
class ArqConfig:
    """Reliable mode: selective-repeat retransmission with TCP's RTO (RFC 6298)."""

    retries: int = 8
    rto_initial_s: float = 1.0  # RFC 6298 initial RTO
    rto_min_s: float = 0.2  # Linux's TCP_RTO_MIN (RFC 6298 says 1 s)
    rto_max_s: float = 60.0  # RFC 6298: at least 60 s

    def __post_init__(self) -> None:
        if not (isinstance(self.retries, int) and self.retries >= 0):
            raise NetmodelsError(f"reliable: retries={self.retries!r} must be a whole number >= 0")
        if not 0 < self.rto_min_s <= self.rto_max_s:
            raise NetmodelsError(f"reliable: rto-min={self.rto_min_s} s must be > 0 and <= "
                                 f"rto-max={self.rto_max_s} s")
        if not self.rto_min_s <= self.rto_initial_s <= self.rto_max_s:
            raise NetmodelsError(f"reliable: rto-init={self.rto_initial_s} s must lie in "
                                 f"[rto-min, rto-max] = [{self.rto_min_s}, {self.rto_max_s}] s")


@dataclass(frozen=True)
class Outage:
    """The link is down (no transmission starts or progresses) in ``[start_s, end_s)``."""

    start_s: float
    end_s: float

    def __post_init__(self) -> None:
        if not (0.0 <= self.start_s < self.end_s and math.isfinite(self.end_s)):
            raise NetmodelsError(f"outage={self.start_s}..{self.end_s}: needs 0 <= start < end")


@dataclass(frozen=True)
class LinkSpec:
    """One direction of a link. ``rate_bps=None`` is unlimited; ``str(spec)`` round-trips."""

    rate_bps: float | None = None
    latency_s: float = 0.0
    jitter_s: float = 0.0
    jitter_dist: str = "uniform"
    jitter_corr: float = 0.0
    reorder: bool = False
    loss: BernoulliLoss | GilbertElliottLoss = field(default_factory=BernoulliLoss)
    queue_bytes: int | None = None
    queue_packets: int | None = None
    mtu_bytes: int = 1500
    overhead_bytes: int = 42  # Ethernet 14 + IPv4 20 + UDP 8
    reliable: ArqConfig | None = None
    trace_path: str | None = None
    outages: tuple[Outage, ...] = ()
    pathloss: PathLossModel | None = None
    contacts: tuple[ContactWindow, ...] = ()  # up only inside these (inline or from the file)
    rendezvous_path: str | None = None  # file of node,t_start_s,t_end_s rows
    rendezvous_node: str | None = None  # whose rows of that file ``contacts`` holds

    def __post_init__(self) -> None:
        if self.rate_bps is not None and not (self.rate_bps > 0 and math.isfinite(self.rate_bps)):
            raise NetmodelsError(f"rate_bps={self.rate_bps!r}: a rate must be > 0 and finite "
                                 f"(None for unlimited)")
        for name in ("latency_s", "jitter_s"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise NetmodelsError(f"{name}={v!r}: must be >= 0 and finite")
        if self.jitter_dist not in JITTER_DISTS:
            raise NetmodelsError(f"jitter_dist={self.jitter_dist!r}: unknown distribution"
                                 f"{did_you_mean(self.jitter_dist, JITTER_DISTS)}; "
                                 f"allowed: {', '.join(JITTER_DISTS)}")
        if not 0.0 <= self.jitter_corr < 1.0:
            raise NetmodelsError(f"jitter_corr={self.jitter_corr!r}: must lie in [0, 1)")
        for name in ("queue_bytes", "queue_packets"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int) and v >= 0):
                raise NetmodelsError(f"{name}={v!r}: must be a whole number >= 0 (None: no limit)")
        if self.queue_bytes is not None and self.queue_packets is not None:
            raise NetmodelsError("queue_bytes and queue_packets are both set: give one limit")
        if not (isinstance(self.mtu_bytes, int) and self.mtu_bytes >= MIN_MTU_BYTES):
            raise NetmodelsError(f"mtu={self.mtu_bytes!r}: must be a whole number of bytes >= "
                                 f"{MIN_MTU_BYTES} (the IPv4 minimum)")
        if not (isinstance(self.overhead_bytes, int) and self.overhead_bytes >= 0):
            raise NetmodelsError(f"overhead={self.overhead_bytes!r}: must be a whole number of "
                                 f"bytes >= 0")
        capacity = [n for n, v in (("a rate", self.rate_bps), ("trace", self.trace_path),
                                   ("pathloss", self.pathloss)) if v is not None]
        if len(capacity) > 1:
            raise NetmodelsError(f"{' and '.join(capacity)} are both set: each gives the link's "
                                 f"capacity, give one")
        ordered = tuple(sorted(self.outages, key=lambda o: o.start_s))
        for a, b in pairwise(ordered):
            if b.start_s < a.end_s:
                raise NetmodelsError(f"outage={_fmt_outage(b)} overlaps outage={_fmt_outage(a)}")
        object.__setattr__(self, "outages", ordered)
        object.__setattr__(self, "contacts", check_windows(self.contacts, "contact="))
        if self.rendezvous_node is not None and self.rendezvous_path is None:
            raise NetmodelsError("rendezvous_node needs rendezvous_path (the file)")

    # -- derived quantities ---------------------------------------------------------------------

    @property
    def payload_per_packet_bytes(self) -> int:
        return payload_per_packet_bytes(self.mtu_bytes)

    @property
    def loss_rate(self) -> float:
        """Long-run packet loss probability of the configured loss model."""
        return self.loss.stationary_loss

    @property
    def has_contacts(self) -> bool:
        """Scheduled connectivity: inline contact windows or a rendezvous file."""
        return bool(self.contacts) or self.rendezvous_path is not None

    @property
    def down_windows(self) -> tuple[tuple[float, float], ...]:
        """Every interval in which the link is down: its outages and, with contact windows,
        everything outside them."""
        if self.rendezvous_path is not None and self.rendezvous_node is None:
            raise NetmodelsError(f"rendezvous={self.rendezvous_path}: the link's node is not "
                                 f"known; resolve it with spec.for_node(name) (or give :node=)")
        out = tuple((o.start_s, o.end_s) for o in self.outages)
        if self.has_contacts:
            out = merge_intervals(out, down_intervals(self.contacts))
        return out

    def for_node(self, node: str) -> LinkSpec:
        """This spec for one node of a rendezvous file (its windows); others are unchanged."""
        if self.rendezvous_path is None:
            return self
        windows = load_contact_file(self.rendezvous_path).for_node(node)
        return replace(self, contacts=windows, rendezvous_node=node)

    @property
    def is_ideal(self) -> bool:
        """No capacity limit, no loss, no jitter, no outage: every message arrives after exactly
        ``latency_s`` (the fast path)."""
        return (self.rate_bps is None and self.trace_path is None and self.pathloss is None
                and self.jitter_s == 0 and self.loss_rate == 0 and not self.outages
                and not self.has_contacts
                and isinstance(self.loss, BernoulliLoss) and self.reliable is None)

    # -- text -----------------------------------------------------------------------------------

    def __str__(self) -> str:
        return ",".join(_terms(self))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able description (for summary files): the spec string and every field."""
        loss: dict[str, Any] = {"model": "bernoulli" if isinstance(self.loss, BernoulliLoss)
                                else "gilbert-elliott", **asdict(self.loss)}
        out = {
            "spec": str(self),
            "rate_bps": self.rate_bps,
            "latency_s": self.latency_s,
            "jitter_s": self.jitter_s,
            "jitter_dist": self.jitter_dist,
            "jitter_corr": self.jitter_corr,
            "reorder": self.reorder,
            "loss": loss,
            "loss_rate": self.loss_rate,
            "queue_bytes": self.queue_bytes,
            "queue_packets": self.queue_packets,
            "mtu_bytes": self.mtu_bytes,
            "overhead_bytes": self.overhead_bytes,
            "reliable": asdict(self.reliable) if self.reliable else None,
            "trace_path": self.trace_path,
            "outages": [[o.start_s, o.end_s] for o in self.outages],
            "pathloss": None if self.pathloss is None else {
                "name": self.pathloss.name, "tx_power_dbm": self.pathloss.tx_power_dbm,
                "pl_d0_db": self.pathloss.pl_d0_db, "exponent": self.pathloss.exponent},
        }
        if self.has_contacts:  # only then: summaries of links without windows stay as they were
            out["contacts"] = [[w.start_s, w.end_s] for w in self.contacts]
            out["rendezvous_path"] = self.rendezvous_path
            out["rendezvous_node"] = self.rendezvous_node
        return out


# -- formatting --------------------------------------------------------------------------------

def _fmt_outage(o: Outage) -> str:
    return f"{units.format_duration(o.start_s)}..{units.format_duration(o.end_s)}"


def _fmt_number(v: float) -> str:
    return units._number(v)


def _terms(s: LinkSpec) -> list[str]:
    out = []
    if s.trace_path is not None:
        out.append(f"trace={s.trace_path}")
    elif s.pathloss is not None:
        base = PATHLOSS_PROFILES.get(s.pathloss.name)
        term = f"pathloss={s.pathloss.name}"
        for key, attr in PATHLOSS_PARAMETERS.items():
            v = getattr(s.pathloss, attr)
            if base is None or v != getattr(base, attr):
                term += f":{key}={_fmt_number(v)}"
        out.append(term)
    else:
        out.append(units.format_rate(s.rate_bps))
    if s.latency_s:
        out.append(units.format_duration(s.latency_s))
    if s.jitter_s:
        term = f"{units.format_duration(s.jitter_s)}-jitter"
        if s.jitter_dist != "uniform":
            term += f":{s.jitter_dist}"
        if s.jitter_corr:
            term += f":corr={units.format_probability(s.jitter_corr)}"
        out.append(term)
    if isinstance(s.loss, GilbertElliottLoss):
        g = s.loss
        out.append(f"ge-loss:p={units.format_probability(g.p)}:r={units.format_probability(g.r)}"
                   f":bad-loss={units.format_probability(g.bad_loss)}"
                   f":good-loss={units.format_probability(g.good_loss)}")
    elif s.loss.p:
        out.append(f"{units.format_probability(s.loss.p)}-loss")
    if s.queue_bytes is not None:
        out.append(f"queue={units.format_size(s.queue_bytes)}")
    if s.queue_packets is not None:
        out.append(f"queue={s.queue_packets}pkts")
    if s.mtu_bytes != 1500:
        out.append(f"mtu={s.mtu_bytes}")
    if s.overhead_bytes != 42:
        out.append(f"overhead={s.overhead_bytes}B")
    if s.reliable is not None:
        term, d = "reliable", ArqConfig()
        for key, attr in _ARQ_KEYS.items():
            v = getattr(s.reliable, attr)
            if v != getattr(d, attr):
                term += f":{key}={v if key == 'retries' else units.format_duration(v)}"
        out.append(term)
    if s.reorder:
        out.append("reorder")
    out.extend(f"outage={_fmt_outage(o)}" for o in s.outages)
    if s.rendezvous_path is not None:
        node = f":node={s.rendezvous_node}" if s.rendezvous_node is not None else ""
        out.append(f"rendezvous={s.rendezvous_path}{node}")
    else:
        out.extend(f"contact={units.format_duration(w.start_s)}..{units.format_duration(w.end_s)}"
                   for w in s.contacts)
    return out


# -- parsing -----------------------------------------------------------------------------------

_ARQ_KEYS = {"retries": "retries", "rto-min": "rto_min_s", "rto-init": "rto_initial_s",
             "rto-max": "rto_max_s"}
_GE_KEYS = {"p": "p", "r": "r", "bad-loss": "bad_loss", "good-loss": "good_loss",
            "1-h": "bad_loss", "1-k": "good_loss"}
_KEYED = ("rate", "latency", "delay", "jitter", "loss", "queue", "mtu", "overhead", "trace",
          "outage", "pathloss", "contact", "rendezvous")
_WORDS = ("unlimited", "reliable", "reorder", "ge-loss", "-jitter", "-loss") + _KEYED


def _options(term: str, head: str, allowed: dict[str, str] | tuple[str, ...],
             flags: tuple[str, ...] = ()) -> tuple[dict[str, str], list[str]]:
    """Split ``head:key=value:flag`` options after ``head``."""
    values: dict[str, str] = {}
    seen_flags: list[str] = []
    for part in term.split(":")[1:]:
        key, eq, value = part.partition("=")
        if not eq and key in flags:
            seen_flags.append(key)
            continue
        if not eq or key not in allowed:
            names = list(allowed) + list(flags)
            raise NetmodelsError(f"{term}: unknown {head} option '{part}'"
                                 f"{did_you_mean(key, names)}; allowed: "
                                 f"{', '.join(f'{k}=...' for k in allowed)}"
                                 f"{', ' if flags else ''}{', '.join(flags)}")
        if key in values:
            raise NetmodelsError(f"{term}: option '{key}' given twice")
        values[key] = value
    return values, seen_flags


def _parse_jitter(term: str, amount: str) -> dict[str, Any]:
    values, flags = _options(term, "jitter", {"corr": "corr"}, JITTER_DISTS)
    if len(flags) > 1:
        raise NetmodelsError(f"{term}: give one distribution, not {', '.join(flags)}")
    out: dict[str, Any] = {"jitter_s": units.parse_duration_s(amount, what="jitter"),
                           "jitter_dist": flags[0] if flags else "uniform"}
    if "corr" in values:
        corr = units.parse_probability(values["corr"], what="jitter correlation")
        if corr >= 1.0:
            raise NetmodelsError(f"{term}: corr={values['corr']} must be < 1")
        out["jitter_corr"] = corr
    return out


def _parse_ge(term: str) -> dict[str, Any]:
    values, _ = _options(term, "ge-loss", _GE_KEYS)
    if "p" not in values:
        raise NetmodelsError(f"{term}: ge-loss needs p=... (Good -> Bad transition probability)")
    kw: dict[str, float] = {}
    for key, text in values.items():
        attr = _GE_KEYS[key]
        if attr in kw:
            raise NetmodelsError(f"{term}: {attr.replace('_', '-')} given twice (via '{key}')")
        kw[attr] = units.parse_probability(text, what=f"ge-loss {key}")
    kw.setdefault("r", 1.0 - kw["p"])
    return {"loss": GilbertElliottLoss(**kw)}


def _parse_reliable(term: str) -> dict[str, Any]:
    values, _ = _options(term, "reliable", _ARQ_KEYS)
    kw: dict[str, Any] = {}
    for key, text in values.items():
        if key == "retries":
            if not text.isdigit():
                raise NetmodelsError(f"{term}: retries={text} must be a whole number >= 0")
            kw["retries"] = int(text)
        else:
            kw[_ARQ_KEYS[key]] = units.parse_duration_s(text, what=key)
    return {"reliable": ArqConfig(**kw)}


def _parse_queue(term: str, value: str) -> dict[str, Any]:
    if value == "unlimited":
        return {"queue_bytes": None, "queue_packets": None}
    number, unit = units.split_quantity(value)
    if unit in units.PACKET_UNITS:
        if number < 0 or number != int(number):
            raise NetmodelsError(f"{term}: a packet limit must be a whole number >= 0")
        return {"queue_packets": int(number), "queue_bytes": None}
    if not unit:
        raise NetmodelsError(f"{term}: give a unit: bytes (B, KB, MB, KiB) or packets (pkts)")
    return {"queue_bytes": units.parse_size_bytes(value, what="queue"), "queue_packets": None}


def _parse_interval(term: str, value: str, name: str, noun: str, example: str,
                    reversed_hint: str = "") -> tuple[float, float]:
    """``START..END`` of an ``outage=`` or ``contact=`` term, in seconds."""
    start, sep, end = value.partition("..")
    if not sep:
        raise NetmodelsError(f"{term}: write {noun} as {name}=START..END (e.g. {example})")
    a = units.parse_duration_s(start, what=f"{name} start")
    b = units.parse_duration_s(end, what=f"{name} end")
    if not b > a:
        raise NetmodelsError(f"{term}: the end must be after the start{reversed_hint}")
    return a, b


def _parse_outage(term: str, value: str) -> Outage:
    return Outage(*_parse_interval(term, value, "outage", "an outage", "outage=10s..12s"))


def _parse_contact(term: str, value: str) -> ContactWindow:
    return ContactWindow(*_parse_interval(term, value, "contact", "a window", "contact=10s..40s",
                                          " (reversed or empty window)"))


def _parse_rendezvous(term: str, value: str) -> dict[str, Any]:
    path, _, rest = value.partition(":node=")
    if not path:
        raise NetmodelsError(f"{term}: give a file of node,t_start_s,t_end_s rows")
    table = load_contact_file(path)  # validate now: fail at load time, not mid-run
    if not rest:
        return {"rendezvous_path": path}
    return {"rendezvous_path": path, "rendezvous_node": rest, "contacts": table.for_node(rest)}


def _parse_pathloss(term: str, value: str) -> dict[str, Any]:
    name = value.split(":")[0]
    values, _ = _options(f"pathloss={value}", "pathloss", PATHLOSS_PARAMETERS)
    overrides = {}
    for key, text in values.items():
        try:
            overrides[PATHLOSS_PARAMETERS[key]] = float(text)
        except ValueError:
            raise NetmodelsError(f"{term}: {key}={text} is not a number") from None
    return {"pathloss": pathloss_profile(name, **overrides)}


def _parse_keyed(term: str, key: str, value: str) -> dict[str, Any]:
    if key == "rate":
        return {"rate_bps": units.parse_rate_bps(value)}
    if key in ("latency", "delay"):
        return {"latency_s": units.parse_duration_s(value, what="latency")}
    if key == "jitter":
        amount = value.split(":")[0]
        return _parse_jitter(f"{amount}-jitter{value[len(amount):]}", amount)
    if key == "loss":
        return {"loss": BernoulliLoss(units.parse_probability(value, what="loss"))}
    if key == "queue":
        return _parse_queue(term, value)
    if key in ("mtu", "overhead"):
        size = units.parse_size_bytes(value, what=key)
        return {"mtu_bytes" if key == "mtu" else "overhead_bytes": size}
    if key == "trace":
        from netmodels.trace import load_mahimahi_trace

        load_mahimahi_trace(value)  # validate now: fail at load time, not mid-run
        return {"trace_path": value}
    if key == "pathloss":
        return _parse_pathloss(term, value)
    if key == "rendezvous":
        return _parse_rendezvous(term, value)
    raise AssertionError(key)


def _parse_term(term: str, presets: PresetRegistry) -> tuple[str, dict[str, Any]]:
    """``(group, fields)``: the group names what the term sets, to catch duplicates."""
    if term == "unlimited":
        return "rate", {"rate_bps": None}
    if term == "reorder":
        return "reorder", {"reorder": True}
    if term == "reliable" or term.startswith("reliable:"):
        return "reliable", _parse_reliable(term)
    if term == "ge-loss" or term.startswith("ge-loss:"):
        return "loss", _parse_ge(term)
    head = term.split(":")[0]
    if head.endswith("-jitter"):
        return "jitter", _parse_jitter(term, head[: -len("-jitter")])
    if term.endswith("-loss"):
        return "loss", {"loss": BernoulliLoss(units.parse_probability(term[:-5], what="loss"))}
    key, eq, value = term.partition("=")
    if eq:
        if key not in _KEYED:
            raise NetmodelsError(f"{term}: unknown link term '{key}='{did_you_mean(key, _KEYED)}; "
                                 f"allowed: {', '.join(k + '=' for k in _KEYED)}")
        group = {"delay": "latency"}.get(key, key)
        if key == "contact":
            return "contact", {"contact": _parse_contact(term, value)}
        return ("outage" if key == "outage" else group), (
            {"outage": _parse_outage(term, value)} if key == "outage"
            else _parse_keyed(term, key, value))
    if term in presets:
        return "preset", {"preset": term}
    if units.is_quantity(term):
        _, unit = units.split_quantity(term)
        if unit in units.RATE_UNITS_BPS:
            return "rate", {"rate_bps": units.parse_rate_bps(term)}
        if unit in units.TIME_UNITS_PER_S:
            return "latency", {"latency_s": units.parse_duration_s(term, what="latency")}
        raise units._unknown_unit(term, unit, {
            "rate": tuple(units.RATE_UNITS_BPS), "time": tuple(units.TIME_UNITS_PER_S)})
    m = re.match(r"^([-+.0-9]+[A-Za-z%]*)(-[A-Za-z]+)$", term)
    hint = (did_you_mean(m.group(2), ("-jitter", "-loss")).replace("'-", f"'{m.group(1)}-")
            if m else did_you_mean(term, list(_WORDS) + list(presets.names())))
    raise NetmodelsError(
        f"{term}: unknown link term{hint}; "
        f"expected a rate (128kbps), a latency (50ms), 10ms-jitter, 1%-loss, ge-loss:p=..., "
        f"queue=, mtu=, overhead=, reliable, trace=, outage=, reorder, pathloss=, contact=, "
        f"rendezvous=, or a preset "
        f"({', '.join(presets.names())})")


def parse_link(text: str, presets: PresetRegistry | None = None) -> LinkSpec:
    """Parse a link spec string (see the module docstring) into a validated ``LinkSpec``."""
    # --- issue 17 hook: ``plugin:NAME[:ARGS]`` is an installed link-model plugin ---
    if isinstance(text, str) and text.strip().startswith("plugin:"):
        from netmodels.plugins import parse_plugin_link

        return parse_plugin_link(text)
    # --- end of hook ---
    if presets is None:
        from netmodels.presets import presets as default_presets

        presets = default_presets
    if not isinstance(text, str) or not text.strip():
        raise NetmodelsError(f"link spec {text!r}: empty; give e.g. 128kbps,50ms or a preset "
                             f"({', '.join(presets.names())})")
    seen: dict[str, str] = {}
    base: LinkSpec | None = None
    changes: dict[str, Any] = {}
    outages: list[Outage] = []
    contacts: list[ContactWindow] = []
    for raw in text.split(","):
        term = raw.strip()
        if not term:
            raise NetmodelsError(f"link spec {text!r}: empty term (two commas in a row?)")
        try:
            group, values = _parse_term(term, presets)
        except NetmodelsError as exc:
            if str(exc).startswith(term):
                raise
            raise NetmodelsError(f"{term}: {exc}") from None
        if group in seen and group not in ("outage", "contact"):
            raise NetmodelsError(f"link spec {text!r}: '{term}' sets the {group} again "
                                 f"(already set by '{seen[group]}')")
        seen[group] = term
        if group == "preset":
            base = presets.get(values["preset"])
        elif group == "outage":
            outages.append(values["outage"])
        elif group == "contact":
            contacts.append(values["contact"])
        else:
            changes.update(values)
    spec = base or LinkSpec()
    if outages:
        changes["outages"] = tuple(outages)
    if contacts:
        if "rendezvous" in seen:
            raise NetmodelsError(f"link spec {text!r}: give contact= windows or a rendezvous= "
                                 f"file, not both")
        changes["contacts"] = tuple(contacts)
    if "rate" in seen or "trace" in seen or "pathloss" in seen:  # a new capacity replaces the old
        changes = {"rate_bps": None, "trace_path": None, "pathloss": None, **changes}
    try:
        return replace(spec, **changes)
    except NetmodelsError as exc:
        raise NetmodelsError(f"link spec {text!r}: {exc}") from None
