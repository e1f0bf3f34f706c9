"""The link engine: one transmitter's event arithmetic, without SimPy.

An engine is fed messages in time order (``submit(t, port, size)``) and works out, for each packet,
when the transmitter takes it, when its last bit leaves, whether it is lost and when it arrives.
With FIFO scheduling a packet's fate is fixed the moment it is queued (nothing that comes later
can overtake it), so a datagram message is resolved at once. Retransmissions (reliable mode) and
round-robin picks depend on the future; they are *internal events* at known times, which the caller
lets happen with ``advance(t)`` (``submit`` does it first; ``next_event_s()`` says when the next one
is due). ``simulate_trace`` and the SimPy ``Link`` drive one engine the same way, so they agree
exactly.

Ports are the senders sharing one transmitter (one for a plain link, one per robot on a shared
medium). Each port has its own loss process, its own rate (distance-dependent quality) and, in
reliable mode, its own RTT estimate and in-order stream. Rules at equal times: internal events
before a submit; a retransmission joins the queue before the transmitter picks its next packet.
"""

from __future__ import annotations

import heapq
import math
from array import array
from bisect import bisect_right
from collections import deque
from itertools import accumulate, chain, repeat

import numpy as np

from netmodels.loss import BernoulliLossProcess, GilbertElliottLossProcess
from netmodels.maths import (
    admits,
    backed_off_rto_s,
    finish_with_outages_s,
    jitter_offsets_s,
    payload_per_packet_bytes,
    rto_update,
    skip_outages,
)
from netmodels.linkspec import GilbertElliottLoss, LinkSpec

_INF = math.inf
_NAN = math.nan
PENDING, DELIVERED, QUEUE_FULL, LOST, RETRIES_EXHAUSTED = -1, 0, 1, 2, 3
REASONS = {PENDING: "pending", DELIVERED: "", QUEUE_FULL: "queue-full", LOST: "lost",
           RETRIES_EXHAUSTED: "retries-exhausted"}


T_SEND, T_EVENT, T_LEFT, REASON, SIZE, PORT, WIRE, DROPPED, RECEIVED, LOST_BYTES, RETX = range(11)
NCOL = 11


class MessageLog:
    """One row per message, in submission order, stored flat in one ``array('d')`` (compact, and
    one ``extend`` per message). Byte counts are exact as doubles (below 2**53).

    Times in seconds: ``t_send``; ``t_event`` (delivery, or when the loss became final; NaN
    while pending); ``t_left`` (the transmitter has finished the message's first transmissions).
    Wire bytes: ``wire`` (the message's packets), ``dropped`` (drop-tail), ``received`` and
    ``lost`` (every transmission, retransmissions included), ``retx`` (retransmitted)."""

    COLUMNS = ("t_send", "t_event", "t_left", "reason", "size", "port", "wire", "dropped",
               "received", "lost", "retx")

    def __init__(self) -> None:
        self.data = array("d")

    def __len__(self) -> int:
        return len(self.data) // NCOL

    def get(self, i: int, col: int) -> float:
        return self.data[i * NCOL + col]

    def row(self, i: int) -> list[float]:
        return self.data[i * NCOL:(i + 1) * NCOL].tolist()

    def add(self, i: int, col: int, value: float) -> None:
        self.data[i * NCOL + col] += value

    def set(self, i: int, col: int, value: float) -> None:
        self.data[i * NCOL + col] = value

    def columns(self) -> dict[str, np.ndarray]:
        """A copy of every column as a numpy array (float64)."""
        table = np.array(self.data, dtype=float).reshape(-1, NCOL)
        return {c: table[:, j] for j, c in enumerate(self.COLUMNS)}


class _Offsets:
    """Jitter offsets (seconds), in transmission order, drawn in blocks."""

    __slots__ = ("_buf", "_corr", "_dist", "_i", "_jitter_s", "_rng", "_z")

    def __init__(self, rng: np.random.Generator, jitter_s: float, dist: str, corr: float):
        self._rng, self._jitter_s, self._dist, self._corr = rng, jitter_s, dist, corr
        self._z = 0.0
        self._buf: list[float] = []
        self._i = 0

    def next(self) -> float:
        i = self._i
        if i < len(self._buf):
            self._i = i + 1
            return self._buf[i]
        return self.take(1)[0]

    def take(self, n: int) -> list[float]:
        i, j = self._i, self._i + n
        if j <= len(self._buf):
            self._i = j
            return self._buf[i:j]
        out = self._buf[i:]
        while len(out) < n:
            block, self._z = jitter_offsets_s(self._rng, 512, self._jitter_s, self._dist,
                                              self._corr, self._z)
            self._buf = block.tolist()
            need = min(n - len(out), len(self._buf))
            out.extend(self._buf[:need])
            self._i = need
        return out

    def take_array(self, n: int) -> np.ndarray:
        """``take(n)`` as a numpy array (the same floats, without a list per block)."""
        rest = self._buf[self._i:]
        if n <= len(rest):
            self._i += n
            return np.array(rest[:n], dtype=float)
        parts = [np.array(rest, dtype=float)]
        need = n - len(rest)
        while need > 0:
            block, self._z = jitter_offsets_s(self._rng, 512, self._jitter_s, self._dist,
                                              self._corr, self._z)
            parts.append(block[:need])
            self._i = min(need, 512)
            need -= 512
        self._buf = block.tolist()  # the last block, partly used
        return np.concatenate(parts)


class _Port:
    __slots__ = (
        "extra_loss",
        "hol_s",
        "loss",
        "losses_in",
        "qb",
        "qp",
        "rate_bps",
        "rto_s",
        "rttvar",
        "samples",
        "srtt",
        "stream",
        "waiting",
    )

    def __init__(self, spec: LinkSpec, rng: np.random.Generator):
        loss_rng, extra_rng = rng.spawn(2)
        if isinstance(spec.loss, GilbertElliottLoss):
            g = spec.loss
            self.loss = GilbertElliottLossProcess(g.p, g.r, g.bad_loss, g.good_loss, loss_rng)
        else:
            self.loss = BernoulliLossProcess(spec.loss.p, loss_rng)
        self.extra_loss = BernoulliLossProcess(0.0, extra_rng)  # distance-dependent loss
        self.losses_in = self.loss.losses_in  # the combined form once extra loss is set
        self.rate_bps = spec.rate_bps
        # reliable: the RTT estimate (RFC 6298) and the current RTO
        self.srtt: float | None = None
        self.rttvar = 0.0
        self.rto_s = spec.reliable.rto_initial_s if spec.reliable else 0.0
        self.samples: list[tuple[float, float]] = []  # heap of (ack arrival time, RTT sample)
        self.stream: deque[_Msg] = deque()  # reliable: messages not yet released, in order
        self.hol_s = -_INF  # reliable: when the previous message of the stream was released
        self.waiting: deque = deque()  # round robin: (msg, k, wire, attempt, t_arrival)
        self.qb = 0  # bytes / packets of this port waiting for the transmitter
        self.qp = 0

    def set_extra_loss(self, p: float) -> None:
        self.extra_loss.set_p(p)
        self.losses_in = self._combined_losses_in if p > 0.0 else self.loss.losses_in

    def _combined_losses_in(self, n: int) -> list[int]:
        lost = self.loss.losses_in(n)
        if self.extra_loss.p > 0.0:
            extra = self.extra_loss.losses_in(n)
            if extra:
                lost = sorted(set(lost).union(extra))
        return lost


class _Msg:
    """A message whose fate depends on future events (reliable mode, round robin)."""

    __slots__ = (
        "arrived",
        "idx",
        "missing",
        "pending",
        "port",
        "reason",
        "settled",
        "t_fail",
        "t_fate",
        "t_left",
        "t_send",
        "untransmitted",
    )

    def __init__(self, idx: int, port: int, t_send: float, n: int):
        self.idx, self.port, self.t_send = idx, port, t_send
        self.arrived: list[float | None] = [None] * n
        self.missing = n  # packets not yet arrived
        self.untransmitted = n  # first transmissions not yet made (or dropped)
        self.pending: list[float] = []  # times of the retransmissions scheduled
        self.reason = DELIVERED  # until the message is lost or given up
        self.t_fail = _INF  # when the sender gives it up
        self.t_fate = t_send  # latest (would-be) arrival of any transmission so far
        self.t_left = t_send
        self.settled = False


class _FifoQueue:
    """Packets waiting for a FIFO transmitter: when it takes each (non-decreasing), cumulative
    wire bytes, and their senders. The backlog at ``t`` is found by bisection."""

    __slots__ = ("cum", "head", "port", "ready")

    def __init__(self) -> None:
        self.ready: list[float] = []
        self.cum: list[int] = [0]  # cum[i]: wire bytes of the packets before ready[i]
        self.port: list[int] = []
        self.head = 0  # packets before head have been taken

    def drain(self, t: float) -> None:
        r, h = self.ready, self.head
        if h < len(r) and r[h] <= t:
            h = bisect_right(r, t, h)
            if h > 4096 and 2 * h > len(r):  # forget what was taken long ago
                del r[:h], self.cum[:h], self.port[:h]
                h = 0
            self.head = h

    def push(self, ready: float, w: int, port: int) -> None:
        self.ready.append(ready)
        self.cum.append(self.cum[-1] + w)
        self.port.append(port)

    def bytes(self) -> int:
        return self.cum[-1] - self.cum[self.head]

    def packets(self) -> int:
        return len(self.ready) - self.head

    def of_port(self, port: int) -> tuple[int, int]:
        h, cum = self.head, self.cum
        b = p = 0
        for i, q in enumerate(self.port[h:], start=h):
            if q == port:
                b += cum[i + 1] - cum[i]
                p += 1
        return b, p


class Engine:
    """One transmitter, FIFO (``scheduling='fifo'``) or packet-by-packet round robin over ports."""

    def __init__(self, spec: LinkSpec, rng: np.random.Generator, *, scheduling: str = "fifo",
                 record_queue: bool = True, _general_path: bool = False):
        if scheduling not in ("fifo", "round-robin"):
            raise ValueError(f"scheduling={scheduling!r}")
        self.spec = spec
        self.log = MessageLog()
        self.resolved: list[int] = []  # indices of messages resolved; the caller empties it
        self._rr = scheduling == "round-robin"
        jitter_rng, self._ports_rng = rng.spawn(2)
        self._jit = (_Offsets(jitter_rng, spec.jitter_s, spec.jitter_dist, spec.jitter_corr)
                     if spec.jitter_s > 0 else None)
        self._ports: list[_Port] = []
        self._mtu = spec.mtu_bytes
        self._per = payload_per_packet_bytes(spec.mtu_bytes)
        self._overhead = spec.overhead_bytes
        self._latency = spec.latency_s
        self._reorder = spec.reorder
        self._qlim_b = spec.queue_bytes
        self._qlim_p = spec.queue_packets
        self._limited = spec.queue_bytes is not None or spec.queue_packets is not None
        self._outages = spec.down_windows  # outages, and outside any contact windows
        self._k_out = 0
        self._cursor = None
        if spec.trace_path is not None:
            from netmodels.trace import TraceCursor, load_mahimahi_trace

            self._cursor = TraceCursor(load_mahimahi_trace(spec.trace_path), self._outages)
        self._plain = self._cursor is None and not self._outages
        self._arq = spec.reliable
        self._general = self._rr or self._arq is not None or _general_path
        self._busy = 0.0  # when the transmitter is next free
        self._last_rx = -_INF
        self._queue = _FifoQueue()  # FIFO: the packets waiting for the transmitter
        self._rr_waiting = 0  # round robin: packets waiting, all ports
        self._rr_next = 0
        self._events: list = []  # heap of (time, seq, msg, k, wire, attempt): retransmissions
        self._seq = 0
        self._record_queue = record_queue
        self.queue_t_s = array("d")  # backlog (bytes, all ports) after each submit
        self.queue_bytes = array("q")

    # -- ports and quality --------------------------------------------------------------------

    def add_port(self) -> int:
        (rng,) = self._ports_rng.spawn(1)
        self._ports.append(_Port(self.spec, rng))
        port = len(self._ports) - 1
        if self.spec.pathloss is not None:
            self.set_distance_m(port, 0.0)
        return port

    def set_quality(self, port: int, rate_bps: float | None, extra_loss: float) -> None:
        """From now on ``port`` sends at ``rate_bps``, with an extra independent loss."""
        p = self._ports[port]
        p.rate_bps = rate_bps
        p.set_extra_loss(extra_loss)

    def set_distance_m(self, port: int, distance_m: float) -> None:
        """Distance-dependent quality (needs a ``pathloss`` spec)."""
        rate_bps, loss = self.spec.pathloss.quality_at(distance_m)
        self.set_quality(port, rate_bps, loss)

    def port_rate_bps(self, port: int) -> float | None:
        return self._ports[port].rate_bps

    @property
    def n_ports(self) -> int:
        return len(self._ports)

    @property
    def round_robin(self) -> bool:
        return self._rr

    # -- bulk replay (netmodels.bulk) -----------------------------------------------------------

    @property
    def bulk_capable(self) -> bool:
        """One port, FIFO, datagram, no trace and no down windows: every packet's timing follows
        from the arrivals alone, so a whole trace can be worked out at once."""
        return not self._general and self._plain and len(self._ports) == 1

    def bulk_fates(self, port: int, n: int) -> tuple[list[int], np.ndarray | None]:
        """The next ``n`` transmissions of ``port``: the indices of the lost ones and their
        jitter offsets in seconds (None without jitter), drawn exactly as packet by packet."""
        lost = self._ports[port].losses_in(n)
        return lost, (self._jit.take_array(n) if self._jit is not None else None)

    @property
    def latency_s(self) -> float:
        return self._latency

    @property
    def reorder(self) -> bool:
        return self._reorder

    # -- queries --------------------------------------------------------------------------------

    def next_event_s(self) -> float:
        """Time of the next internal event (inf if none)."""
        t = self._events[0][0] if self._events else _INF
        if self._rr_waiting and self._busy < t:
            t = self._busy
        return t

    def backlog(self, t: float, port: int | None = None) -> tuple[int, int]:
        """``(bytes, packets)`` waiting for the transmitter at ``t`` (the packet it holds is not
        counted), of one port or of all ports. Call ``advance(t)`` first."""
        if self._rr:
            if port is None:
                return sum(p.qb for p in self._ports), self._rr_waiting
            return self._ports[port].qb, self._ports[port].qp
        q = self._queue
        q.drain(t)
        if port is None or len(self._ports) == 1:
            return q.bytes(), q.packets()
        return q.of_port(port)

    def busy_until_s(self) -> float:
        return self._busy

    def _fits(self, w: int, qb: int, qp: int) -> bool:
        return admits(qb, qp, w, self._qlim_b, self._qlim_p)

    # -- capacity and propagation ------------------------------------------------------------------

    def _occupy(self, ready: float, w: int, rate_bps: float | None) -> tuple[float, float]:
        """``(start, end)`` of a transmission of ``w`` wire bytes taken at ``ready``."""
        if self._cursor is not None:
            return self._cursor.transmit(ready, w)
        s = 0.0 if rate_bps is None else w * 8.0 / rate_bps
        if not self._outages:
            return ready, ready + s
        start, k = skip_outages(ready, self._outages, self._k_out)
        end, self._k_out = finish_with_outages_s(start, s, self._outages, k)
        return start, end

    def _arrival(self, end: float, offset: float, lost: bool) -> float:
        """When a packet whose last bit left at ``end`` arrives (or would have, if lost).
        Without ``reorder`` no packet overtakes one that arrived before it."""
        d = self._latency + offset
        rx = end + (max(0.0, d))
        if not lost:
            if not self._reorder and rx < self._last_rx:
                rx = self._last_rx
            self._last_rx = rx
        return rx

    # -- submitting ---------------------------------------------------------------------------------

    def submit(self, t: float, port: int, size_bytes: int) -> int:
        """Offer a message of ``size_bytes`` at ``t`` (non-decreasing); returns its log index."""
        if self._events and self._events[0][0] <= t or self._rr_waiting:
            self.advance(t)
        idx = len(self.log.data) // NCOL
        per, oh = self._per, self._overhead
        if size_bytes <= per:
            n, wf, wl = 1, per + oh, (max(0, size_bytes)) + oh
        else:
            n = -(-size_bytes // per)
            wf, wl = per + oh, size_bytes - (n - 1) * per + oh
        wire = (n - 1) * wf + wl
        if self._general:
            self._submit_general(t, idx, port, n, wf, wl, size_bytes, wire)
        else:
            self._submit_fifo_datagram(t, idx, port, n, wf, wl, size_bytes, wire)
        if self._record_queue:
            self.queue_t_s.append(t)
            if self._rr:
                self.queue_bytes.append(self.backlog(t)[0])
            else:  # nothing queued by this submit is taken at t itself
                q = self._queue
                self.queue_bytes.append(q.cum[-1] - q.cum[q.head])
        return idx

    def _submit_fifo_datagram(self, t: float, idx: int, port: int, n: int, wf: int, wl: int,
                              size_bytes: int, wire: int) -> None:
        """The hot path: FIFO, no ARQ. Every packet's fate is known now."""
        q = self._queue
        ready_at = q.ready
        if q.head < len(ready_at) and ready_at[q.head] <= t:
            q.drain(t)
        P = self._ports[port]
        rate = P.rate_bps
        busy = self._busy
        if not self._plain:
            self._submit_fifo_datagram_timed(t, idx, port, n, wf, wl, size_bytes, wire, P)
            return
        # The transmitter takes the first packet at once if it is idle; the others wait (unless
        # the rate is unlimited: then nothing ever waits). Drop-tail on the waiting ones: the
        # full packets that fit are a prefix, then the (smaller) last packet may still fit.
        straight = busy <= t
        if n == 1 and rate is not None:  # the most common case, kept short
            wait = not straight
            if wait and self._limited:
                cum = q.cum
                if not self._fits(wl, cum[-1] - cum[q.head], len(ready_at) - q.head):
                    self.log.data.extend((t, t, t, QUEUE_FULL, size_bytes, port, wire, wire, 0,
                                          0, 0))
                    self.resolved.append(idx)
                    return
            if wait:
                q.push(busy, wl, port)
            end = (busy if wait else t) + wl * 8.0 / rate
            self._busy = end
            self._finish_fifo_datagram(t, idx, port, size_bytes, wire, [end], P, 0, 0, wf, wl,
                                       True)
            return
        if rate is None:
            n_full, last_ok, dropped, n_dropped, ready0 = n - 1, True, 0, 0, t
        else:
            ready0 = t if straight else busy
            n_full = n - 1  # full packets admitted
            last_ok = True
            dropped = n_dropped = 0
            if self._limited:
                cum = q.cum
                qb, qp = cum[-1] - cum[q.head], len(ready_at) - q.head
                waiting_full = n - 1 - (1 if straight and n > 1 else 0)
                lim_b, lim_p = self._qlim_b, self._qlim_p
                if lim_b is not None:
                    f = min(waiting_full, max(lim_b - qb, 0) // wf)
                    used = qb + f * wf
                    last_ok = (straight and n == 1) or used + wl <= lim_b
                else:
                    f = min(waiting_full, max(lim_p - qp, 0))
                    last_ok = (straight and n == 1) or qp + f + 1 <= lim_p
                n_full = f + (n - 1 - waiting_full)
                dropped = (n - 1 - n_full) * wf + (0 if last_ok else wl)
                n_dropped = n - n_full - last_ok
        m = n_full + last_ok
        if m == 0:
            self.log.data.extend((t, t, t, QUEUE_FULL, size_bytes, port, wire, dropped, 0, 0, 0))
            self.resolved.append(idx)
            return
        if rate is None:
            ends = [t] * m
            self._busy = t
        else:  # exact sequential sums, as the packet-by-packet path computes them
            acc = list(accumulate(chain((ready0,), repeat(wf * 8.0 / rate, n_full),
                                        (wl * 8.0 / rate,) if last_ok else ())))
            ends = acc[1:]
            # each waiting packet is taken when the previous one has left
            taken = acc[1:-1] if straight else acc[:-1]
            if taken:
                first_waits = 0 if straight else 1
                k_full = n_full - 1 + first_waits if n > 1 else 0
                wires = chain(repeat(wf, k_full), (wl,) if last_ok and len(taken) > k_full else ())
                sums = accumulate(wires, initial=q.cum[-1])
                next(sums)
                ready_at.extend(taken)
                q.cum.extend(sums)
                q.port.extend(repeat(port, len(taken)))
            self._busy = ends[-1]
        self._finish_fifo_datagram(t, idx, port, size_bytes, wire, ends, P, dropped, n_dropped,
                                   wf, wl, last_ok)

    def _finish_fifo_datagram(self, t: float, idx: int, port: int, size_bytes: int, wire: int,
                              ends: list[float], P: _Port, dropped: int, n_dropped: int, wf: int,
                              wl: int, last_ok: bool) -> None:
        """Loss and delay of the admitted packets (full ones, then the last if ``last_ok``)
        whose last bits leave at ``ends``; log the message."""
        m = len(ends)
        lost = P.losses_in(m)
        lost_wire = 0
        if lost:
            lost_wire = len(lost) * wf
            if last_ok and lost[-1] == m - 1:
                lost_wire += wl - wf
        t_left = ends[-1]
        if self._jit is None:
            t_fate = t_left + self._latency
        elif m == 1:
            t_fate = self._arrival(t_left, self._jit.next(), bool(lost))
        else:
            t_fate = self._fates_jitter_bulk(ends, lost)
        reason = QUEUE_FULL if n_dropped else (LOST if lost else DELIVERED)
        self.log.data.extend((t, t_fate, t_left, reason, size_bytes, port, wire, dropped,
                              wire - dropped - lost_wire, lost_wire, 0))
        self.resolved.append(idx)

    def _submit_fifo_datagram_timed(self, t: float, idx: int, port: int, n: int, wf: int,
                                    wl: int, size_bytes: int, wire: int, P: _Port) -> None:
        """FIFO datagram with outages or a capacity trace: packet by packet."""
        q = self._queue
        rate = P.rate_bps
        busy = self._busy
        dropped = n_dropped = 0
        ends: list[float] = []
        wires: list[int] = []
        for k in range(n):
            w = wl if k == n - 1 else wf
            if busy > t:
                if self._limited and not self._fits(w, q.bytes(), q.packets()):
                    dropped += w
                    n_dropped += 1
                    continue
                q.push(busy, w, port)
                ready = busy
            else:
                ready = t
            busy = self._occupy(ready, w, rate)[1]
            ends.append(busy)
            wires.append(w)
        self._busy = busy
        m = len(ends)
        lost_wire = 0
        lost: list[int] = []
        if m:
            lost = P.losses_in(m)
            for i in lost:
                lost_wire += wires[i]
            t_left = ends[-1]
            if self._jit is not None:
                t_fate = self._fates_jitter(ends, lost)
            else:
                t_fate = ends[-1] + self._latency
        else:
            t_left = t_fate = t
        reason = QUEUE_FULL if n_dropped else (LOST if lost else DELIVERED)
        self.log.data.extend((t, t_fate, t_left, reason, size_bytes, port, wire, dropped,
                              wire - dropped - lost_wire, lost_wire, 0))
        self.resolved.append(idx)

    def _fates_jitter_bulk(self, ends: list[float], lost: list[int]) -> float:
        """``_fates_jitter`` without a Python-level loop per packet (same floats): a packet
        that arrives is held back to the previous arrival, so the latest arrival is the latest
        raw one or the previous message's last arrival."""
        lat = self._latency
        raw = [e + max(0.0, lat + o) for e, o in zip(ends, self._jit.take(len(ends)))]
        t_fate = max(raw)
        if len(lost) < len(raw):
            if lost:
                gone = set(lost)
                arrived = max(r for i, r in enumerate(raw) if i not in gone)
            else:
                arrived = t_fate
            if self._reorder:
                self._last_rx = arrived  # unused when reordering
            elif self._last_rx > arrived:
                t_fate = max(t_fate, self._last_rx)
            else:
                self._last_rx = arrived
        return t_fate

    def _fates_jitter(self, ends: list[float], lost: list[int]) -> float:
        offs = self._jit.take(len(ends))
        lost_set = set(lost)
        t_fate = -_INF
        for i, end in enumerate(ends):
            rx = self._arrival(end, offs[i], i in lost_set)
            t_fate = max(t_fate, rx)
        return t_fate

    # -- the general path: reliable and/or round robin ---------------------------------------------

    def advance(self, t: float) -> None:
        """Let every internal event due at or before ``t`` happen."""
        events = self._events
        while True:
            te = events[0][0] if events else _INF
            tp = self._busy if self._rr_waiting else _INF
            if te <= tp:
                if te > t or te == _INF:
                    return
                _, _, msg, k, w, attempt = heapq.heappop(events)
                self._retransmit(te, msg, k, w, attempt)
            else:
                if tp > t:
                    return
                self._rr_pick()

    def _submit_general(self, t: float, idx: int, port: int, n: int, wf: int, wl: int,
                        size_bytes: int, wire: int) -> None:
        self.log.data.extend((t, _NAN, _NAN, PENDING, size_bytes, port, wire, 0, 0, 0, 0))
        msg = _Msg(idx, port, t, n)
        P = self._ports[port]
        if self._arq is not None:
            P.stream.append(msg)
        q = self._queue
        if not self._rr:
            q.drain(t)
        for k in range(n):
            w = wf if k < n - 1 else wl
            if self._rr:
                if self._busy <= t and not self._rr_waiting:
                    self._send(t, msg, k, w, 0, P)
                elif self._limited and not self._fits(w, P.qb, P.qp):
                    self._drop(msg, w)
                else:
                    self._wait(msg, k, w, 0, t, P)
            elif self._busy > t and self._limited and not self._fits(w, q.bytes(), q.packets()):
                self._drop(msg, w)
            else:
                self._take_fifo(t, msg, k, w, 0, P)
        self._settle(msg)

    def _drop(self, msg: _Msg, w: int) -> None:
        self.log.add(msg.idx, DROPPED, w)
        msg.missing -= 1
        self._fail(msg, QUEUE_FULL, msg.t_send)
        self._one_transmitted(msg)

    def _one_transmitted(self, msg: _Msg) -> None:
        """One more of ``msg``'s packets was transmitted (first time) or dropped."""
        msg.untransmitted -= 1
        if msg.untransmitted == 0:
            self.log.set(msg.idx, T_LEFT, msg.t_left)

    def _wait(self, msg: _Msg, k: int, w: int, attempt: int, t: float, P: _Port) -> None:
        P.waiting.append((msg, k, w, attempt, t))
        P.qb += w
        P.qp += 1
        self._rr_waiting += 1

    def _take_fifo(self, t: float, msg: _Msg, k: int, w: int, attempt: int, P: _Port) -> None:
        busy = self._busy
        if busy > t:
            self._queue.push(busy, w, msg.port)
            self._send(busy, msg, k, w, attempt, P)
        else:
            self._send(t, msg, k, w, attempt, P)

    def _rr_pick(self) -> None:
        """The transmitter is free: serve the next port (cyclically) that has a packet waiting."""
        ports = self._ports
        n = len(ports)
        i = self._rr_next
        while not ports[i].waiting:
            i = (i + 1) % n
        self._rr_next = (i + 1) % n
        P = ports[i]
        msg, k, w, attempt, t_arrival = P.waiting.popleft()
        P.qb -= w
        P.qp -= 1
        self._rr_waiting -= 1
        self._send(max(self._busy, t_arrival), msg, k, w, attempt, P)
        self._settle(msg)

    def _retransmit(self, t: float, msg: _Msg, k: int, w: int, attempt: int) -> None:
        msg.pending.remove(t)
        arrived = msg.arrived[k]
        if msg.t_fail <= t or (arrived is not None and arrived + self._latency <= t):
            self._settle(msg)  # the message was given up, or an ack came back in the meantime
            return
        P = self._ports[msg.port]
        if self._rr:
            self._wait(msg, k, w, attempt, t, P)
        else:
            self._queue.drain(t)
            self._take_fifo(t, msg, k, w, attempt, P)
        self._settle(msg)

    def _fail(self, msg: _Msg, reason: int, t: float) -> None:
        """The sender gives ``msg`` up at ``t`` (the earliest such time wins)."""
        if t < msg.t_fail:
            msg.t_fail, msg.reason = t, reason

    def _send(self, ready: float, msg: _Msg, k: int, w: int, attempt: int, P: _Port) -> None:
        """Transmit packet ``k`` of ``msg`` (taken at ``ready``); draw its loss and delay; apply
        datagram or ARQ rules."""
        start, end = self._occupy(ready, w, P.rate_bps)
        self._busy = end
        lost = bool(P.losses_in(1))
        rx = self._arrival(end, self._jit.next() if self._jit is not None else 0.0, lost)
        log, i = self.log, msg.idx
        if attempt == 0:
            msg.t_left = max(msg.t_left, end)
            self._one_transmitted(msg)
        else:
            log.add(i, RETX, w)
        if lost:
            log.add(i, LOST_BYTES, w)
        else:
            log.add(i, RECEIVED, w)
        msg.t_fate = max(msg.t_fate, rx)
        arq = self._arq
        if arq is None:
            if lost and msg.reason == DELIVERED:
                msg.reason = LOST
            return
        samples = P.samples  # the RTO uses the RTT samples whose acks are back by ``start``
        while samples and samples[0][0] <= start:
            _, rtt = heapq.heappop(samples)
            P.srtt, P.rttvar, P.rto_s = rto_update(P.srtt, P.rttvar, rtt, arq.rto_min_s,
                                                   arq.rto_max_s)
        expiry = start + backed_off_rto_s(P.rto_s, attempt, arq.rto_max_s)
        if not lost:
            arrived = msg.arrived[k]
            if arrived is None:
                msg.arrived[k] = rx
                msg.missing -= 1
            elif rx < arrived:
                msg.arrived[k] = rx
            ack = rx + self._latency
            if attempt == 0 and ack <= expiry:  # Karn: no samples from retransmitted packets
                heapq.heappush(samples, (ack, ack - start))
        arrived = msg.arrived[k]
        if msg.t_fail > expiry and (arrived is None or arrived + self._latency > expiry):
            if attempt < arq.retries:  # the timer fires before an ack is back
                self._seq += 1
                heapq.heappush(self._events, (expiry, self._seq, msg, k, w, attempt + 1))
                msg.pending.append(expiry)
            elif arrived is None:
                self._fail(msg, RETRIES_EXHAUSTED, expiry)

    def _settle(self, msg: _Msg) -> None:
        """Resolve ``msg`` once nothing can change its outcome; in reliable mode release the
        stream in order (head-of-line blocking: a message waits for every earlier one)."""
        if msg.settled:
            return
        if self._arq is None:
            if msg.untransmitted == 0:
                msg.settled = True
                self._record(msg, msg.t_fate)
            return
        if msg.t_fail == _INF:
            if msg.missing > 0:
                return
        elif msg.untransmitted > 0 or any(t < msg.t_fail for t in msg.pending):
            return
        msg.settled = True
        P = self._ports[msg.port]
        stream = P.stream
        while stream and stream[0].settled:
            head = stream.popleft()
            if head.t_fail == _INF:
                t = max(head.arrived)
            else:
                t = max(head.t_fail, head.t_fate)
            t = max(t, P.hol_s)
            P.hol_s = t
            self._record(head, t)

    def _record(self, msg: _Msg, t_event: float) -> None:
        log, i = self.log, msg.idx
        log.set(i, T_EVENT, t_event)
        log.set(i, T_LEFT, msg.t_left)
        log.set(i, REASON, msg.reason)
        self.resolved.append(i)
