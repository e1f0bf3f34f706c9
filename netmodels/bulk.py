"""Replay a whole trace through a plain FIFO datagram link at once (numpy, no per-packet Python).

Applies where ``Engine.bulk_capable`` holds (one sender, no ARQ, no capacity trace, no outage or
contact window) and the queue never overflows: unlimited, or a limit that this trace's backlog
never reaches (checked before anything random is drawn; otherwise the caller replays packet by
packet). Within that domain the result is *identical* to the engine's: the same floats
(``netmodels.fifo``, then the same additions and maxima), the same loss pattern and jitter draws
under the same seed (losses and offsets are drawn for the packets in transmission order, which
is what the engine does message by message; both processes are indifferent to how the draws are
grouped). ``tests/netmodels/test_bulk.py`` checks it over random specs and traces.
"""

from __future__ import annotations

import numpy as np

from netmodels.engine import Engine
from netmodels.fifo import fifo_departures_s

PROBE_MESSAGES = 512  # a limited queue is first checked on this many messages


def _packets(sizes: np.ndarray, per: int, overhead: int
             ) -> tuple[np.ndarray, np.ndarray | None]:
    """Wire bytes of every packet in order, and each message's first packet (None when every
    message is one packet)."""
    n_pkts = np.maximum(1, -(-sizes // per))
    last = sizes - (n_pkts - 1) * per + overhead  # an empty message is one empty packet
    if n_pkts.max(initial=1) == 1:
        return last, None
    first = np.zeros(len(sizes), dtype=np.int64)
    np.cumsum(n_pkts[:-1], out=first[1:])
    wire = np.full(int(n_pkts.sum()), per + overhead, dtype=np.int64)
    wire[first + n_pkts - 1] = last
    return wire, first


def _overflows(engine: Engine, t: np.ndarray, start: np.ndarray, wire: np.ndarray,
               first: np.ndarray | None) -> bool:
    """Would drop-tail drop any packet? A packet waits (joins the queue) unless it is the first of
    its message and the transmitter is free; at each message's arrival, what waits (earlier
    packets not yet taken, plus the message's own waiting ones) must fit the limit."""
    if first is None:
        waits = start > t
    else:
        waits = np.ones(len(wire), dtype=bool)
        waits[first] = start[first] > t
    if not waits.any():
        return False
    ready = start[waits]  # non-decreasing: when each waiting packet is taken
    taken_by = np.searchsorted(ready, t, side="right")  # waiting packets already taken at t[i]
    n_wait = np.cumsum(waits)
    last_pkt = np.arange(len(t)) if first is None else np.append(first[1:], len(wire)) - 1
    own = waits[last_pkt]  # the message's last packet waits iff any of its packets does
    lim_b, lim_p = engine.spec.queue_bytes, engine.spec.queue_packets
    if lim_p is not None:
        backlog_p = n_wait[last_pkt] - taken_by
        if (backlog_p[own] > lim_p).any():
            return True
    if lim_b is not None:
        cum = np.concatenate(([0], np.cumsum(wire[waits])))
        backlog_b = cum[n_wait[last_pkt]] - cum[taken_by]
        if (backlog_b[own] > lim_b).any():
            return True
    return False


def _timing(engine: Engine, port: int, t: np.ndarray, sizes: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray] | None:
    """``(wire bytes, first packets, end_s)`` per packet, or None if the queue overflows."""
    spec = engine.spec
    wire, first = _packets(sizes, spec.payload_per_packet_bytes, spec.overhead_bytes)
    rate = engine.port_rate_bps(port)
    if rate is None:  # nothing ever waits: every packet leaves when its message is offered
        if first is None:
            return wire, first, t
        return wire, first, np.repeat(t, np.diff(np.append(first, len(wire))))
    arrival = t if first is None else np.full(len(wire), -np.inf)
    if first is not None:
        arrival[first] = t
    start, ends = fifo_departures_s(arrival, wire * 8.0 / rate, engine.busy_until_s())
    limited = spec.queue_bytes is not None or spec.queue_packets is not None
    if limited and _overflows(engine, t, start, wire, first):
        return None
    return wire, first, ends


def replay_bulk(engine: Engine, port: int, t: np.ndarray, sizes: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """``(t_event_s, delivered)`` per message (``t`` non-decreasing, ``sizes`` whole bytes), or
    None when the queue would overflow (nothing has been drawn from the engine's streams then).
    ``engine`` must be fresh and ``bulk_capable``."""
    spec = engine.spec
    limited = spec.queue_bytes is not None or spec.queue_packets is not None
    if limited and len(t) > PROBE_MESSAGES and engine.port_rate_bps(port) is not None:
        # an overflow early in the trace is found at a fraction of the cost (the first
        # messages' timing does not depend on the later ones), and the engine takes over
        if _timing(engine, port, t[:PROBE_MESSAGES], sizes[:PROBE_MESSAGES]) is None:
            return None
    timing = _timing(engine, port, t, sizes)
    if timing is None:
        return None
    wire, first, ends = timing
    lost, offsets = engine.bulk_fates(port, len(wire))
    lost_pkt = np.zeros(len(wire), dtype=bool)
    lost_pkt[lost] = True
    if first is None:
        lost_msg = lost_pkt
    else:
        lost_msg = np.add.reduceat(lost_pkt, first) > 0
    delivered = ~lost_msg
    if offsets is None:
        last_end = ends if first is None else ends[np.append(first[1:], len(wire)) - 1]
        return last_end + engine.latency_s, delivered
    raw = ends + np.maximum(0.0, engine.latency_s + offsets)
    if first is None:
        latest, latest_ok = raw, np.where(lost_pkt, -np.inf, raw)
    else:
        latest = np.maximum.reduceat(raw, first)
        latest_ok = np.maximum.reduceat(np.where(lost_pkt, -np.inf, raw), first)
    if engine.reorder:
        return latest, delivered
    # no overtaking: a message that arrives is held back to the latest earlier arrival
    held = np.empty(len(t))
    held[0] = -np.inf
    np.maximum.accumulate(latest_ok[:-1], out=held[1:])
    return np.where(delivered, np.maximum(latest, held), latest), delivered
