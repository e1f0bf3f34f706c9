"""``simulate_trace``: replay messages through one link without SimPy, and its CSV front end.

The replay drives the same engine as the SimPy ``Link`` in the same way, so
``simulate_trace(spec, sends, seed)`` returns exactly what a ``Link(env, spec,
numpy.random.default_rng(seed))`` delivers for messages sent at the same times.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from itertools import chain
from pathlib import Path

import numpy as np

from netmodels.bulk import replay_bulk
from netmodels.engine import DELIVERED, NCOL, REASON, T_EVENT, Engine
from netmodels.errors import NetmodelsError
from netmodels.grammar import parse_link
from netmodels.linkspec import LinkSpec


METHODS = ("auto", "engine", "bulk")


def _as_arrays(sends) -> np.ndarray:
    """``sends`` as an (N, 2) float array; a list of pairs is read without numpy's slow generic
    conversion when every item is a pair of numbers."""
    if isinstance(sends, np.ndarray):
        return sends.astype(float, copy=False) if sends.size else np.zeros((0, 2))
    if isinstance(sends, list) and sends:
        try:
            if set(map(len, sends)) == {2}:
                return np.fromiter(chain.from_iterable(sends), float,
                                   2 * len(sends)).reshape(-1, 2)
        except (TypeError, ValueError):
            pass  # not pairs of numbers: numpy's conversion below gives the error
    try:
        return np.asarray(sends, dtype=float) if len(sends) else np.zeros((0, 2))
    except (TypeError, ValueError) as exc:
        raise NetmodelsError(f"sends: expected a sequence of (t_send_s, size_bytes) pairs of "
                             f"numbers ({exc})") from None


def _validated(sends) -> tuple[np.ndarray, np.ndarray]:
    arr = _as_arrays(sends)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise NetmodelsError(f"sends: expected a sequence of (t_send_s, size_bytes) pairs, got "
                             f"an array of shape {arr.shape}")
    t, size = arr[:, 0], arr[:, 1]
    bad_t = ~(np.isfinite(t) & (t >= 0))
    if bad_t.any():
        i = int(np.flatnonzero(bad_t)[0])
        raise NetmodelsError(f"sends[{i}]: t_send_s={float(t[i])!r} must be finite and >= 0")
    bad_s = ~((size >= 0) & (size == np.floor(size)) & np.isfinite(size))
    if bad_s.any():
        i = int(np.flatnonzero(bad_s)[0])
        raise NetmodelsError(f"sends[{i}]: size_bytes={float(size[i]):g} must be a whole number "
                             f">= 0")
    return t, size.astype(np.int64)


def simulate_trace(spec: LinkSpec | str, sends: Sequence[tuple[float, int]] | np.ndarray,
                   seed: int = 0, *, distance_m: float | Callable[[float], float] | None = None,
                   method: str = "auto") -> list[float | None]:
    """Per message (in the order given), its delivery time in seconds, or None if it was lost.

    ``sends`` holds ``(t_send_s, size_bytes)`` (a sequence of pairs or an (N, 2) array); messages
    sent at the same time keep their order. ``distance_m`` (a number, or a function of the send
    time) feeds a ``pathloss`` spec.

    ``method``: ``auto`` replays a plain FIFO datagram link (no ``reliable``, ``trace=``,
    ``outage=``, contact windows or distance function) whose queue this trace never overflows in
    bulk with numpy (``netmodels.bulk``), anything else packet by packet (``engine``); both
    give identical results. ``engine`` forces the packet-by-packet replay, ``bulk`` the bulk one
    (an error where it does not apply).
    """
    if method not in METHODS:
        raise NetmodelsError(f"method={method!r}: unknown; allowed: {', '.join(METHODS)}")
    spec = parse_link(spec) if isinstance(spec, str) else spec
    if not isinstance(spec, LinkSpec):
        raise NetmodelsError(f"{getattr(spec, 'label', lambda: spec)()}: simulate_trace replays a "
                             f"netmodels link spec, not a link-model plugin")
    t, sizes = _validated(sends)
    order = None
    if len(t) > 1 and (t[1:] < t[:-1]).any():
        order = np.argsort(t, kind="stable")
        t, sizes = t[order], sizes[order]
    if distance_m is not None and spec.pathloss is None:
        raise NetmodelsError(f"distance_m needs a pathloss=... spec (got {spec})")
    engine = Engine(spec, np.random.default_rng(seed), record_queue=False)
    port = engine.add_port()
    if distance_m is not None and not callable(distance_m):
        engine.set_distance_m(port, float(distance_m))
    if not len(t):
        return []
    fates = None
    if method != "engine" and engine.bulk_capable and not callable(distance_m):
        fates = replay_bulk(engine, port, t, sizes)
    if fates is None:
        if method == "bulk":
            raise NetmodelsError(f"method='bulk': does not apply to {spec} with this trace "
                                 f"(it needs a plain FIFO datagram link whose queue never "
                                 f"overflows and no distance function)")
        fates = _replay_engine(engine, port, t, sizes, distance_m)
    t_event, delivered = fates
    if order is not None:  # back to the order given
        back = np.argsort(order)
        t_event, delivered = t_event[back], delivered[back]
    out: list[float | None] = t_event.tolist()
    for i in np.flatnonzero(~delivered).tolist():
        out[i] = None
    return out


def _replay_engine(engine: Engine, port: int, t: np.ndarray, sizes: np.ndarray,
                   distance_m: float | Callable[[float], float] | None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``(t_event_s, delivered)`` per message, packet by packet."""
    times, sizes_l = t.tolist(), sizes.tolist()
    submit = engine.submit
    if callable(distance_m):
        for ti, size in zip(times, sizes_l):
            engine.advance(ti)
            engine.set_distance_m(port, float(distance_m(ti)))
            submit(ti, port, size)
    else:
        for ti, size in zip(times, sizes_l):
            submit(ti, port, size)
    engine.advance(math.inf)
    table = np.frombuffer(engine.log.data, dtype=float).reshape(-1, NCOL)
    return table[:, T_EVENT].copy(), table[:, REASON] == DELIVERED


# -- CSV ---------------------------------------------------------------------------------------

REQUIRED_COLUMNS = ("t_send_s", "size_bytes")


def read_sends_csv(path: str | Path) -> tuple[list[str], list[list[str]], list[tuple[float, int]]]:
    """``(header, rows, sends)`` of a CSV file with columns ``t_send_s,size_bytes`` (others are
    kept). A malformed file raises a NetmodelsError naming the file and line."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise NetmodelsError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_sends_csv(text, str(path))


def parse_sends_csv(text: str, path: str = "<csv>"
                    ) -> tuple[list[str], list[list[str]], list[tuple[float, int]]]:
    """``read_sends_csv`` on text; ``path`` names it in errors."""
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise NetmodelsError(f"{path}:1: empty file; expected a header t_send_s,size_bytes") \
            from None
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise NetmodelsError(f"{path}:1: missing column(s) {', '.join(missing)}; the header must "
                             f"name t_send_s and size_bytes (got {','.join(header)})")
    it, isz = header.index("t_send_s"), header.index("size_bytes")
    rows, sends = [], []
    for row in reader:
        lineno = reader.line_num
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise NetmodelsError(f"{path}:{lineno}: {len(row)} fields, the header has "
                                 f"{len(header)}")
        try:
            t = float(row[it])
        except ValueError:
            raise NetmodelsError(f"{path}:{lineno}: t_send_s={row[it]!r} is not a number") \
                from None
        if not (math.isfinite(t) and t >= 0):
            raise NetmodelsError(f"{path}:{lineno}: t_send_s={row[it]!r} must be finite and >= 0")
        try:
            size = int(row[isz])
        except ValueError:
            raise NetmodelsError(f"{path}:{lineno}: size_bytes={row[isz]!r} is not a whole "
                                 f"number") from None
        if size < 0:
            raise NetmodelsError(f"{path}:{lineno}: size_bytes={size} must be >= 0")
        rows.append(row)
        sends.append((t, size))
    return header, rows, sends


def replay_csv_text(header: list[str], rows: list[list[str]],
                    delivered: list[float | None]) -> str:
    """The input rows with a ``t_delivered_s`` column (empty when lost)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*header, "t_delivered_s"])
    for row, t in zip(rows, delivered):
        w.writerow([*row, "" if t is None else repr(t)])
    return buf.getvalue()
