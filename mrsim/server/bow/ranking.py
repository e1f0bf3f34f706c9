"""Ranking a query's scores: the best entries first, sorting only what the caller reads."""

from __future__ import annotations

import numpy as np


def best_first(total: np.ndarray, min_score: float, top_k: int):
    """Indices of entries with a score > 0 and >= ``min_score``, best first (ties: lower index).

    Sorts only a short head (argpartition) and the rest only if the caller reads past it,
    e.g. when ``exclude`` drops many entries.
    """
    live = np.flatnonzero((total > 0.0) & (total >= min_score))
    if not len(live):
        return
    scores = total[live]
    head = min(len(live), 4 * top_k + 16)
    if head < len(live):
        cut = -np.partition(-scores, head - 1)[head - 1]
        first = live[scores >= cut]  # the head, with every entry tied at its last score
    else:
        first = live
    order = first[np.lexsort((first, -total[first]))]
    yield from order.tolist()
    if len(first) < len(live):
        seen = np.zeros(len(total), dtype=bool)
        seen[first] = True
        rest = live[~seen[live]]
        yield from rest[np.lexsort((rest, -total[rest]))].tolist()
