"""Scheduled contact windows (rendezvous connectivity): outside its windows a link is down.

Two ways to give them in a link spec:

* inline, one term per window: ``contact=10s..40s,contact=90s..120s``;
* a file shared by several links, one row per window, ``node,t_start_s,t_end_s`` (the first
  row may name those columns, ``robot`` for ``node`` too; a row starting with ``#`` is a
  comment): ``rendezvous=windows.csv``. A
  link reads the rows of its own node: ``LinkSpec.for_node(name)`` (a ``Link`` built from a spec
  whose file has not been resolved for a node is an error).

Outside the windows the link behaves as during an ``outage=``: no transmission starts or
progresses, packets wait in the transmit queue (drop-tail applies) and go when contact returns
(store-and-forward; what waits beside the link is the sender's business: its send policy);
packets already propagating still arrive. After the last window the link stays down.

Errors name the file, the row and the problem: reversed or empty windows, overlapping windows
of one node, non-numeric or negative times, a wrong number of columns.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

from netmodels.errors import NetmodelsError

NEVER_S = 1e9  # "down for good" after the last window: later than any simulation (~31 years)
HEADER = ("node", "t_start_s", "t_end_s")
HEADER_ALIASES = {"robot": "node"}


@dataclass(frozen=True)
class ContactWindow:
    """The link is up in ``[start_s, end_s)``."""

    start_s: float
    end_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and math.isfinite(self.end_s)):
            raise NetmodelsError(f"contact={self.start_s}..{self.end_s}: times must be finite")
        if self.start_s < 0:
            raise NetmodelsError(f"contact={self.start_s}..{self.end_s}: the start must be >= 0")
        if not self.end_s > self.start_s:
            raise NetmodelsError(f"contact={self.start_s}..{self.end_s}: the end must be after "
                                 f"the start (reversed or empty window)")


def check_windows(windows, where: str) -> tuple[ContactWindow, ...]:
    """Sorted windows, or an error naming ``where`` when two overlap."""
    ordered = tuple(sorted(windows, key=lambda w: w.start_s))
    for a, b in pairwise(ordered):
        if b.start_s < a.end_s:
            raise NetmodelsError(f"{where}: window {b.start_s:g}..{b.end_s:g} s overlaps "
                                 f"{a.start_s:g}..{a.end_s:g} s")
    return ordered


def down_intervals(windows: tuple[ContactWindow, ...]) -> tuple[tuple[float, float], ...]:
    """The complement of sorted, disjoint ``windows`` on [0, NEVER_S): when the link is down."""
    out = []
    t = 0.0
    for w in windows:
        if w.start_s > t:
            out.append((t, w.start_s))
        t = max(t, w.end_s)
    if t < NEVER_S:
        out.append((t, NEVER_S))
    return tuple(out)


def merge_intervals(*groups) -> tuple[tuple[float, float], ...]:
    """Union of several lists of ``(start, end)`` intervals, sorted and disjoint."""
    items = sorted(iv for g in groups for iv in g)
    out: list[list[float]] = []
    for a, b in items:
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return tuple((a, b) for a, b in out)


def _number(text: str, path: str, row: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise NetmodelsError(f"{path}: row {row}: {column} {text.strip()!r} is not a "
                             f"number") from None
    if not math.isfinite(value):
        raise NetmodelsError(f"{path}: row {row}: {column} {text.strip()!r} is not finite")
    return value


@dataclass(frozen=True)
class ContactFile:
    """A parsed rendezvous file: per node its sorted windows and the row it first appears on."""

    path: str
    windows: dict[str, tuple[ContactWindow, ...]]
    first_row: dict[str, int]

    def for_node(self, node: str) -> tuple[ContactWindow, ...]:
        if node not in self.windows:
            raise NetmodelsError(f"rendezvous={self.path}: no contact windows for {node!r} "
                                 f"(nodes in the file: {', '.join(sorted(self.windows))})")
        return self.windows[node]


def load_contact_file(path: str | Path) -> ContactFile:
    """Parse a ``node,t_start_s,t_end_s`` file (see the module doc)."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise NetmodelsError(f"rendezvous={path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise NetmodelsError(f"rendezvous={path}: cannot read: {exc}") from None
    rows: dict[str, list[tuple[int, ContactWindow]]] = {}
    first = True
    for i, cells in enumerate(csv.reader(text.splitlines()), start=1):
        if not cells or not "".join(cells).strip() or cells[0].lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in cells]
        header, first = first and tuple(HEADER_ALIASES.get(c, c) for c in cells) == HEADER, False
        if header:  # the first row that is not a comment may name the columns
            continue
        if len(cells) != 3:
            raise NetmodelsError(f"{path}: row {i}: expected 3 columns (node,t_start_s,t_end_s), "
                                 f"got {len(cells)}")
        node, a, b = cells
        if not node:
            raise NetmodelsError(f"{path}: row {i}: empty node name")
        start = _number(a, str(path), i, "t_start_s")
        end = _number(b, str(path), i, "t_end_s")
        if start < 0:
            raise NetmodelsError(f"{path}: row {i}: t_start_s {a} is negative")
        if not end > start:
            raise NetmodelsError(f"{path}: row {i}: t_end_s {b} is not after t_start_s {a} "
                                 f"(reversed or empty window)")
        rows.setdefault(node, []).append((i, ContactWindow(start, end)))
    if not rows:
        raise NetmodelsError(f"{path}: no contact windows (rows of node,t_start_s,t_end_s)")
    out, first = {}, {}
    for node, items in rows.items():
        first[node] = min(row for row, _ in items)
        items.sort(key=lambda x: x[1].start_s)
        for (_, a), (row_b, b) in pairwise(items):
            if b.start_s < a.end_s:
                raise NetmodelsError(f"{path}: row {row_b}: window {b.start_s:g}..{b.end_s:g} s "
                                     f"of {node} overlaps its window {a.start_s:g}..{a.end_s:g} s")
        out[node] = tuple(w for _, w in items)
    return ContactFile(str(path), out, first)
