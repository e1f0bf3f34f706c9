"""SimPy links: a thin wrapper that feeds an ``Engine`` and turns its results into events.

``Link(env, spec, rng)`` is one direction of one link; ``SharedMedium(env, spec, rng)`` is one
transmitter that several senders contend for (``medium.link(name)`` gives each its ``Link``).
``send`` returns an event whose value is a ``Delivery``, firing when the message is delivered or
when its loss is final. A link whose spec is ideal (no rate limit, loss, jitter or outage) costs one
timeout per message.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from netmodels.engine import DELIVERED, REASONS, T_LEFT, Engine, MessageLog
from netmodels.errors import NetmodelsError
from netmodels.grammar import parse_link
from netmodels.linkspec import LinkSpec
from netmodels.maths import message_wire_bytes

_INF = math.inf
_TIME_EPS_S = 1e-9


@dataclass(frozen=True, slots=True)
class Delivery:
    """What became of one message. Times in simulation seconds; ``t_event_s`` is when the event
    fired (the delivery, or when the loss became final); ``reason`` is ``''`` when delivered, else
    ``'queue-full'``, ``'lost'`` or ``'retries-exhausted'``."""

    message_id: Any
    delivered: bool
    t_sent_s: float
    t_delivered_s: float | None
    t_event_s: float
    t_left_queue_s: float
    size_bytes: int
    wire_bytes: int
    retransmitted_bytes: int
    reason: str
    payload: Any = None

    @property
    def latency_s(self) -> float | None:
        return None if self.t_delivered_s is None else self.t_delivered_s - self.t_sent_s


@dataclass(frozen=True, eq=False)
class LinkStats:
    """Counters at time ``t_s``. A message counts as offered (and its drop-tail drops as dropped)
    when sent, and as delivered or lost when resolved; until then its wire bytes are in flight, so
    ``wire_bytes_offered + wire_bytes_retransmitted == wire_bytes_received + wire_bytes_lost +
    wire_bytes_dropped + wire_bytes_in_flight`` at every instant."""

    t_s: float
    messages_offered: int
    messages_delivered: int
    messages_lost: int
    messages_in_flight: int
    bytes_offered: int  # message payload
    bytes_delivered: int
    wire_bytes_offered: int  # payload + per-packet overhead, first transmissions
    wire_bytes_sent: int  # put on the wire, retransmissions included
    wire_bytes_received: int  # every copy that arrived
    wire_bytes_dropped: int  # drop-tail at the queue
    wire_bytes_lost: int  # lost on the channel
    wire_bytes_retransmitted: int
    wire_bytes_in_flight: int
    queue_bytes: int  # backlog now
    queue_t_s: np.ndarray  # backlog samples (at each send, after it)
    queue_bytes_samples: np.ndarray
    latency_s: np.ndarray  # per delivered message, in send order

    def to_dict(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if not isinstance(v, np.ndarray)}
        out["mean_latency_s"] = float(self.latency_s.mean()) if self.latency_s.size else None
        return out


def stats_from_log(log: MessageLog, t_s: float, queue_bytes: int, queue_t_s, queue_bytes_samples,
                   port: int | None = None) -> LinkStats:
    c = log.columns()
    if port is not None:
        keep = c["port"] == port
        c = {k: v[keep] for k, v in c.items()}
    # SimPy fires an event at now + (t_event - now), which can round a hair off t_event: compare
    # to within a nanosecond. NaN (pending) compares False.
    sent = c["t_send"] <= t_s + _TIME_EPS_S
    resolved = sent & (c["t_event"] <= t_s + _TIME_EPS_S)
    ok = resolved & (c["reason"] == DELIVERED)
    gone = resolved & ~ok
    wire_offered = int(c["wire"][sent].sum())
    dropped = int(c["dropped"][sent].sum())
    retx = int(c["retx"][resolved].sum())
    return LinkStats(
        t_s=t_s,
        messages_offered=int(sent.sum()),
        messages_delivered=int(ok.sum()),
        messages_lost=int(gone.sum()),
        messages_in_flight=int((sent & ~resolved).sum()),
        bytes_offered=int(c["size"][sent].sum()),
        bytes_delivered=int(c["size"][ok].sum()),
        wire_bytes_offered=wire_offered,
        wire_bytes_sent=wire_offered - dropped + retx,
        wire_bytes_received=int(c["received"][resolved].sum()),
        wire_bytes_dropped=dropped,
        wire_bytes_lost=int(c["lost"][resolved].sum()),
        wire_bytes_retransmitted=retx,
        wire_bytes_in_flight=int((c["wire"] - c["dropped"])[sent & ~resolved].sum()),
        queue_bytes=queue_bytes,
        queue_t_s=np.array(queue_t_s),
        queue_bytes_samples=np.array(queue_bytes_samples),
        latency_s=(c["t_event"] - c["t_send"])[ok],
    )


def delivery_from_row(row: list[float], message_id: Any, payload: Any) -> Delivery:
    t_send, t_event, t_left, reason, size, _port, wire, _dropped, _received, _lost, retx = row
    delivered = reason == DELIVERED
    return Delivery(message_id, delivered, t_send, t_event if delivered else None, t_event,
                    t_left, int(size), int(wire), int(retx), REASONS[int(reason)], payload)


class _Driver:
    """Feeds one engine from SimPy and fires the events of the messages it resolves."""

    def __init__(self, env, engine: Engine):
        self.env = env
        self.engine = engine
        self._pending: dict[int, tuple[Any, Any, Any]] = {}  # idx -> (event, message_id, payload)
        self._left: dict[int, Any] = {}  # idx -> left-queue event not yet scheduled
        self._wake_at = _INF

    def submit(self, port: int, message_id: Any, size_bytes: int, payload: Any,
               want_left: bool) -> tuple[Any, Any]:
        env, engine = self.env, self.engine
        now = env.now
        idx = engine.submit(now, port, size_bytes)
        resolved = engine.resolved
        if len(resolved) == 1 and resolved[0] == idx:  # the common case: known at once
            resolved.clear()
            d = self._delivery(idx, message_id, payload)
            ev = env.timeout(d.t_event_s - now, d)
        else:
            ev = env.event()
            self._pending[idx] = (ev, message_id, payload)
            self._dispatch()
        left = None
        if want_left:
            t_left = engine.log.get(idx, T_LEFT)
            if not math.isnan(t_left):  # known now
                left = env.timeout(t_left - now)
            else:
                left = env.event()
                self._left[idx] = left
        if engine.next_event_s() < self._wake_at:
            self._arm()
        return ev, left

    def _delivery(self, idx: int, message_id: Any, payload: Any) -> Delivery:
        return delivery_from_row(self.engine.log.row(idx), message_id, payload)

    def _dispatch(self) -> None:
        env = self.env
        now = env.now
        for idx in self.engine.resolved:
            ev, message_id, payload = self._pending.pop(idx)
            d = self._delivery(idx, message_id, payload)
            env.timeout(max(d.t_event_s - now, 0.0)).callbacks.append(
                lambda _e, ev=ev, d=d: ev.succeed(d))
        self.engine.resolved.clear()
        if self._left:
            log = self.engine.log
            for idx in list(self._left):
                t_left = log.get(idx, T_LEFT)
                if not math.isnan(t_left):  # known now
                    left = self._left.pop(idx)
                    env.timeout(max(t_left - now, 0.0)).callbacks.append(
                        lambda _e, left=left: left.succeed())

    def _arm(self) -> None:
        t_next = self.engine.next_event_s()
        self._wake_at = t_next
        if t_next < _INF:
            self.env.timeout(max(t_next - self.env.now, 0.0)).callbacks.append(
                lambda _e, t=t_next: self._wake(t))

    def _wake(self, t: float) -> None:
        if t != self._wake_at:
            return  # superseded by an earlier wake-up
        self._wake_at = _INF
        self.engine.advance(t)
        self._dispatch()
        self._arm()

    def catch_up(self) -> None:
        """Let the engine's internal events up to now happen (before a query or a change)."""
        if self.engine.next_event_s() <= self.env.now:
            self.engine.advance(self.env.now)
            self._dispatch()
            self._arm()


class Link:
    """One direction of a link in a SimPy world: ``Link(env, spec, rng, name="")``.

    ``spec`` is a ``LinkSpec`` or a spec string; ``rng`` a ``numpy.random.Generator`` (give each
    link its own stream, spawned from the scenario's ``SeedSequence``). ``distance_fn(t_s)``, if
    given, is asked for the sender-receiver distance at each send (``pathloss`` specs)."""

    def __init__(self, env, spec: LinkSpec | str, rng: np.random.Generator | None = None,
                 name: str = "", *, distance_fn: Callable[[float], float] | None = None,
                 _driver: _Driver | None = None):
        self.env = env
        self.spec = parse_link(spec) if isinstance(spec, str) else spec
        self.name = name
        self._distance_fn = distance_fn
        if distance_fn is not None and self.spec.pathloss is None:
            raise NetmodelsError(f"link {name!r}: distance_fn needs a pathloss=... spec "
                                 f"(got {self.spec})")
        self._ideal = _driver is None and self.spec.is_ideal
        if self._ideal:  # the fast path: every message arrives after exactly the latency
            self._log = MessageLog()
            self._driver = None
            return
        if _driver is None:
            if rng is None:
                raise NetmodelsError(f"link {name!r}: spec {self.spec} is random; pass rng=")
            _driver = _Driver(env, Engine(self.spec, rng))
        self._driver = _driver
        self._port = _driver.engine.add_port()

    # -- sending --------------------------------------------------------------------------------

    def send(self, message_id: Any, size_bytes: int, payload: Any = None):
        """Offer a message now; the returned event's value is its ``Delivery``."""
        return self._send(message_id, size_bytes, payload, False)[0]

    def send_message(self, message_id: Any, size_bytes: int, payload: Any = None):
        """Like ``send``, also returning an event that fires when the transmitter has finished
        the message's (first) transmission, i.e. when it has left the transmit queue."""
        return self._send(message_id, size_bytes, payload, True)

    def _send(self, message_id, size_bytes, payload, want_left):
        if not (isinstance(size_bytes, (int, np.integer)) and size_bytes >= 0):
            raise NetmodelsError(f"link {self.name!r}: size_bytes={size_bytes!r} must be a "
                                 f"whole number >= 0")
        if self._ideal:
            return self._send_ideal(message_id, int(size_bytes), payload, want_left)
        if self._distance_fn is not None:
            self.set_distance_m(self._distance_fn(self.env.now))
        return self._driver.submit(self._port, message_id, int(size_bytes), payload, want_left)

    def _send_ideal(self, message_id, size_bytes, payload, want_left):
        env, log, spec = self.env, self._log, self.spec
        now = env.now
        t = now + spec.latency_s
        wire = message_wire_bytes(size_bytes, spec.mtu_bytes, spec.overhead_bytes)
        log.data.extend((now, t, now, DELIVERED, size_bytes, 0, wire, 0, wire, 0, 0))
        d = Delivery(message_id, True, now, t, t, now, size_bytes, wire, 0, "", payload)
        ev = env.timeout(spec.latency_s, d)
        return ev, (env.timeout(0) if want_left else None)

    # -- state ------------------------------------------------------------------------------------

    @property
    def queue_bytes(self) -> int:
        """Bytes waiting for the transmitter now (this sender's, on a shared medium)."""
        return self._backlog()[0]

    @property
    def queue_packets(self) -> int:
        return self._backlog()[1]

    def _backlog(self) -> tuple[int, int]:
        if self._ideal:
            return 0, 0
        self._driver.catch_up()
        return self._driver.engine.backlog(self.env.now, self._port)

    def time_to_drain_s(self) -> float:
        """How long until the transmitter has sent everything queued now (0 when idle)."""
        if self._ideal:
            return 0.0
        self._driver.catch_up()
        engine = self._driver.engine
        left = max(engine.busy_until_s() - self.env.now, 0.0)
        rate = engine.port_rate_bps(self._port)
        if engine.round_robin and rate is not None:  # waiting packets are not yet timed
            left += engine.backlog(self.env.now)[0] * 8.0 / rate
        return left

    def set_distance_m(self, distance_m: float) -> None:
        """Sender-receiver distance from now on (needs a ``pathloss`` spec)."""
        if self.spec.pathloss is None:
            raise NetmodelsError(f"link {self.name!r}: set_distance_m needs a pathloss=... spec "
                                 f"(got {self.spec})")
        self._driver.catch_up()
        self._driver.engine.set_distance_m(self._port, distance_m)

    @property
    def rate_bps(self) -> float | None:
        """The current rate (it changes with distance on a ``pathloss`` link)."""
        return self.spec.rate_bps if self._ideal else self._driver.engine.port_rate_bps(self._port)

    @property
    def stats(self) -> LinkStats:
        now = self.env.now
        if self._ideal:
            return stats_from_log(self._log, now, 0, [], [])
        self._driver.catch_up()
        engine = self._driver.engine
        shared = engine.n_ports > 1
        return stats_from_log(engine.log, now, self.queue_bytes, engine.queue_t_s,
                              engine.queue_bytes, self._port if shared else None)

    def __repr__(self) -> str:
        return f"Link({self.name!r}, {self.spec})"


class SharedMedium:
    """One transmitter (a WiFi cell, a server's ingress) that several senders contend for.

    ``scheduling='fifo'`` serves packets in arrival order through one queue (the spec's queue
    limit is shared); ``'round-robin'`` keeps one queue per sender (each with the spec's limit)
    and serves them a packet at a time in turn."""

    def __init__(self, env, spec: LinkSpec | str, rng: np.random.Generator,
                 scheduling: str = "fifo", name: str = "medium"):
        if scheduling not in ("fifo", "round-robin"):
            from netmodels.errors import did_you_mean

            raise NetmodelsError(f"scheduling={scheduling!r}: unknown"
                                 f"{did_you_mean(scheduling, ('fifo', 'round-robin'))}; "
                                 f"allowed: fifo, round-robin")
        self.env = env
        self.spec = parse_link(spec) if isinstance(spec, str) else spec
        self.name = name
        self.scheduling = scheduling
        self._driver = _Driver(env, Engine(self.spec, rng, scheduling=scheduling))
        self._links: dict[str, Link] = {}

    def link(self, name: str, *, distance_fn: Callable[[float], float] | None = None) -> Link:
        """The ``Link`` through which sender ``name`` uses the medium (made on first use)."""
        if name not in self._links:
            self._links[name] = Link(self.env, self.spec, None, name, distance_fn=distance_fn,
                                     _driver=self._driver)
        return self._links[name]

    @property
    def stats(self) -> LinkStats:
        """Counters over all senders."""
        self._driver.catch_up()
        engine = self._driver.engine
        return stats_from_log(engine.log, self.env.now, engine.backlog(self.env.now)[0],
                              engine.queue_t_s, engine.queue_bytes)
