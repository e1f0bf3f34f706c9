"""``LinkSpec``: what one direction of a link is (rate, delay, loss, queue, ARQ, capacity over
time, contact windows), validated on construction, and its canonical spec text (``str(spec)``).

The spec *grammar* (text -> ``LinkSpec``) is ``netmodels.grammar``; ``netmodels.spec`` is the
public front of both. ``str(spec)`` writes the grammar's canonical terms, so that
``parse_link(str(spec)) == spec``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from itertools import pairwise
from typing import Any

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
from netmodels.pathloss import PathLossModel

MIN_MTU_BYTES = 68  # the IPv4 minimum MTU (RFC 791)
# the option names of ``reliable:`` (text) -> ArqConfig fields; the grammar reads the same table
ARQ_OPTIONS = {"retries": "retries", "rto-min": "rto_min_s", "rto-init": "rto_initial_s",
               "rto-max": "rto_max_s"}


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
        for key, attr in ARQ_OPTIONS.items():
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
