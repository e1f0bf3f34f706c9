"""A FIFO transmitter's departures in bulk: the queue recurrence vectorised, to the last bit.

Packet ``k`` (in transmission order) is taken when it arrives or when the previous one has left,
whichever is later, and leaves its service time later: ``d[k] = max(a[k], d[k-1]) + s[k]``. The
closed form ``d[k] = C[k] + max_{j<=k} (a[j] - C[j-1])`` (``C``: prefix sums of ``s``) is a running
maximum over prefix sums, one numpy pass; it finds the *busy periods* (where the transmitter
starts afresh). Its floats are not the recurrence's (the prefix sums round differently), so the
departures are then added up again, in order, inside each busy period, exactly as the engine
adds them; every start-afresh decision is checked against those exact departures, and a
near-tie that rounding put on the wrong side is corrected. The result is bit-identical to the
sequential recurrence (``departures_loop_s``, kept as the reference and the fallback).
"""

from __future__ import annotations

import numpy as np

SHORT_PERIOD = 32  # busy periods up to this many packets are summed level by level
MAX_ROUNDS = 6  # decision corrections before the remaining packets are summed one by one


def departures_loop_s(arrival_s: np.ndarray, service_s: np.ndarray, busy_s: float = 0.0
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``(start_s, end_s)`` per packet by the plain recurrence (the engine's own arithmetic:
    taken at once when ``busy <= arrival``, else when the transmitter is free)."""
    starts, ends = [], []
    busy = busy_s
    for a, s in zip(arrival_s.tolist(), service_s.tolist()):
        start = a if busy <= a else busy
        busy = start + s
        starts.append(start)
        ends.append(busy)
    return np.array(starts, dtype=float), np.array(ends, dtype=float)


def _segmented_accumulate(x: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Running sums of ``x`` restarting at each index of ``starts`` (sorted, ``starts[0] == 0``),
    added strictly left to right as a Python loop would (``np.add.accumulate`` is sequential)."""
    out = x.copy()
    lengths = np.empty(len(starts), dtype=np.int64)
    lengths[:-1] = starts[1:] - starts[:-1]
    lengths[-1] = len(x) - starts[-1]
    several = lengths > 1  # a period of one packet is its own sum
    starts, lengths = starts[several], lengths[several]
    long = lengths > SHORT_PERIOD
    for s0, n in zip(starts[long].tolist(), lengths[long].tolist()):
        np.add.accumulate(x[s0:s0 + n], out=out[s0:s0 + n])
    short = ~long
    first, short_len = starts[short], lengths[short]
    if len(short_len):
        # longest first (a radix sort: the lengths are small), so that the periods still going
        # at level k are a prefix
        neg = (SHORT_PERIOD - short_len).astype(np.int16)
        order = np.argsort(neg, kind="stable")
        first, neg = first[order], neg[order]
        for k in range(1, int(short_len.max())):
            m = int(np.searchsorted(neg, SHORT_PERIOD - k, side="left"))  # periods longer than k
            pos = first[:m] + k
            out[pos] = out[pos - 1] + x[pos]
    return out


def fifo_departures_s(arrival_s: np.ndarray, service_s: np.ndarray, busy_s: float = 0.0
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``(start_s, end_s)`` per packet of a FIFO transmitter free from ``busy_s`` on, equal to
    ``departures_loop_s`` bit for bit. ``arrival_s`` may hold ``-inf`` for a packet that follows
    the previous one back to back (the later packets of a message)."""
    a = np.asarray(arrival_s, dtype=float)
    s = np.asarray(service_s, dtype=float)
    n = len(a)
    if n == 0:
        return np.zeros(0), np.zeros(0)
    c = np.cumsum(s)
    head = a - (c - s)
    head[0] = max(a[0], busy_s)
    approx = c + np.maximum.accumulate(head)  # d[k] up to rounding
    prev = np.empty(n)
    prev[0] = busy_s
    prev[1:] = approx[:-1]
    fresh = a >= prev  # the transmitter is free when the packet arrives
    done = 0  # packets before ``done`` are exact and final
    ends = np.empty(n)
    for _ in range(MAX_ROUNDS):
        x = np.where(fresh, s + a, s)
        if not fresh[0]:
            x[0] = busy_s + s[0]
        cut = np.flatnonzero(fresh)
        cut = cut if len(cut) and cut[0] == 0 else np.concatenate(([0], cut))
        ends = _segmented_accumulate(x, cut)
        prev[1:] = ends[:-1]
        exact = a >= prev
        wrong = np.flatnonzero(exact != fresh)
        if not len(wrong):
            starts = np.where(fresh, a, prev)
            return starts, ends
        done = int(wrong[0])
        fresh = exact
    # pathological near-ties: everything before ``done`` is right; finish one by one
    tail_starts, tail_ends = departures_loop_s(a[done:], s[done:],
                                               prev[done] if done else busy_s)
    starts = np.concatenate((np.where(fresh[:done], a[:done], prev[:done]), tail_starts))
    return starts, np.concatenate((ends[:done], tail_ends))
