"""A bounded, approximate place-recognition query: a shortlist from the rarest words' lists.

The exact query (:meth:`BowDatabase.query` without a shortlist) reads every posting list of the
query's words: ~47 postings per database entry with brief256, so its cost grows with the
database. Exact pruning (MaxScore: skip lists whose bounds sum below the k-th best score) did
not bound it on these vectors: a query spreads its L1 mass over ~600 words of ~0.0015 each,
every entry appears in the lists that must be read, and the bound a skipped list leaves is
about the bar itself (measured: 1.7-3x the scan's postings; git branch
``s6-maxscore-experiment``).

:meth:`Shortlist.run` reads the shortest lists (rare words, the most distinctive) up to a
postings budget, keeps the best admitted entries on that partial score and scores them exactly
from the forward index (entry -> words), summing in ascending word order as the scan does, so
the scores it reports are the scan's, bit for bit. Work per query is bounded whatever the
database size; an entry whose score comes mostly from common words can be missed.
"""

from __future__ import annotations

import itertools

import numpy as np


def gather(ptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat offsets of the CSR rows ``rows`` (in that order) and each offset's row position."""
    starts = ptr[rows]
    lens = ptr[rows + 1] - starts
    n = int(lens.sum())
    if not n:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pos = np.repeat(np.arange(len(rows)), lens)
    return np.repeat(starts - (np.cumsum(lens) - lens), lens) + np.arange(n), pos


def exact_scores(fwd_ptr, fwd_word, fwd_weight, entries, q_words, q_weights) -> np.ndarray:
    """L1 scores of ``entries`` from the forward index, summed in ascending word order."""
    offsets, owner = gather(fwd_ptr, entries)
    words = fwd_word[offsets]
    at = np.minimum(np.searchsorted(q_words, words), len(q_words) - 1)
    hit = q_words[at] == words
    contrib = np.minimum(fwd_weight[offsets[hit]], q_weights[at[hit]])
    return np.bincount(owner[hit], weights=contrib, minlength=len(entries))


class Shortlist:
    """One query against the table entries ``0 .. n_table-1`` of a :class:`BowDatabase`."""

    def __init__(self, db, q_words: np.ndarray, q_weights: np.ndarray) -> None:
        self.db, self.q_words, self.q_weights = db, q_words, q_weights
        self.postings = 0  # postings read (lists and forward index)

    def exact(self, entries: np.ndarray) -> np.ndarray:
        fwd = self.db._fwd_ptr.view()
        self.postings += int((fwd[entries + 1] - fwd[entries]).sum())
        return exact_scores(fwd, self.db._fwd_word.view(), self.db._fwd_weight.view(), entries,
                            self.q_words, self.q_weights)

    def run(self, budget_postings: int, n_head: int, admitted) -> tuple[np.ndarray, np.ndarray]:
        """The ``n_head`` admitted entries scoring best on the rarest words' lists
        (``budget_postings`` postings at most, the rarest list at least), with exact scores."""
        d = self.db
        inside = self.q_words < len(d._ptr) - 1
        rows = self.q_words[inside].astype(np.int64)
        row_q = self.q_weights[inside]
        lens = d._ptr[rows + 1] - d._ptr[rows]
        by_len = np.argsort(lens, kind="stable")
        by_len = by_len[lens[by_len] > 0]
        if not len(by_len):
            return np.zeros(0, np.int64), np.zeros(0)
        n = max(1, int(np.searchsorted(np.cumsum(lens[by_len]), budget_postings, side="right")))
        pick = np.sort(by_len[:n])
        offsets, pos = gather(d._ptr, rows[pick])
        self.postings += len(offsets)
        partial = np.bincount(d._entry[offsets], weights=np.minimum(d._weight[offsets], row_q[pick][pos]),
                              minlength=d._n_table)
        seen = np.flatnonzero(partial)
        ranked = seen[np.argsort(-partial[seen], kind="stable")].tolist()
        cand = np.fromiter(itertools.islice((i for i in ranked if admitted(i)), n_head), dtype=np.int64)
        return cand, self.exact(cand)
