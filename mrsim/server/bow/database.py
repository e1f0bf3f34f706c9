"""The place-recognition database: an inverted index (word -> entries) scored with DBoW2's L1
score, touching only the postings of the query's words."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Hashable

import numpy as np

from mrsim.server.bow.ranking import best_first
from mrsim.server.bow.shortlist import Shortlist
from mrsim.server.bow.vector import BowVector


class _Growable:
    """A 1-D array with amortised O(1) appends of whole chunks."""

    __slots__ = ("data", "size")

    def __init__(self, dtype) -> None:
        self.data = np.empty(1024, dtype=dtype)
        self.size = 0

    def extend(self, values: np.ndarray) -> None:
        n = self.size + len(values)
        if n > len(self.data):
            grown = np.empty(max(n, 2 * len(self.data)), dtype=self.data.dtype)
            grown[: self.size] = self.data[: self.size]
            self.data = grown
        self.data[self.size:n] = values
        self.size = n

    def view(self) -> np.ndarray:
        return self.data[: self.size]

    def clear(self) -> None:
        self.size = 0


class BowDatabase:
    """Entries (any hashable key, e.g. ``(robot, kf_id)``) indexed by word for fast queries.

    The inverted index is a CSR table (word -> entries, weights) plus a small append buffer of
    the latest entries; the buffer is merged into the table in O(postings) once it holds
    ``merge_postings`` postings. An add is a few array appends, a query reads only the
    postings of its own words (plus the buffer), so neither loops in Python over words.
    """

    def __init__(self, merge_postings: int = 50_000, shortlist_postings: int | None = None) -> None:
        self._keys: list[Hashable] = []
        self._index_of: dict[Hashable, int] = {}
        self._merge_postings = int(merge_postings)
        # None: exact (read every list of the query's words); a number: shortlist.py's budget
        self.shortlist_postings = shortlist_postings
        self._ptr = np.zeros(1, dtype=np.int64)  # CSR row pointers, one row per word id
        self._entry = np.zeros(0, dtype=np.int32)  # 32-bit: memory traffic is a query's cost
        self._weight = np.zeros(0, dtype=np.float32)
        self._buf_word = _Growable(np.int32)
        self._buf_entry = _Growable(np.int32)
        self._buf_weight = _Growable(np.float32)
        self._n_table = 0  # entries 0 .. n_table-1 sit in the table, the rest in the buffer
        self._fwd_ptr = _Growable(np.int64)  # forward index: entry -> its words and weights
        self._fwd_ptr.extend(np.zeros(1, dtype=np.int64))
        self._fwd_word = _Growable(np.int32)
        self._fwd_weight = _Growable(np.float32)
        self.last_postings: int | None = 0  # postings a shortlist query read (benchmarks)

    def __len__(self) -> int:
        return len(self._keys)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._index_of

    def add(self, entry_key: Hashable, bow: BowVector) -> None:
        if entry_key in self._index_of:
            raise ValueError(f"entry {entry_key!r} is already in the database")
        entry = len(self._keys)
        self._keys.append(entry_key)
        self._index_of[entry_key] = entry
        n = len(bow.word_ids)
        self._buf_word.extend(bow.word_ids.astype(np.int32, copy=False))
        self._buf_entry.extend(np.full(n, entry, dtype=np.int32))
        self._buf_weight.extend(bow.weights.astype(np.float32))
        if self.shortlist_postings is not None:  # only the shortlist reads the forward index
            self._fwd_word.extend(bow.word_ids.astype(np.int32, copy=False))
            self._fwd_weight.extend(bow.weights.astype(np.float32))
            self._fwd_ptr.extend(np.array([self._fwd_word.size], dtype=np.int64))
        if self._buf_word.size >= self._merge_postings:
            self._merge()

    def _merge(self) -> None:
        """Fold the buffer into the CSR table; each word keeps its entries in insertion order."""
        words = self._buf_word.view()
        if not len(words):
            return
        n_rows = max(len(self._ptr) - 1, int(words.max()) + 1)
        old_counts = np.diff(self._ptr)
        old_counts = np.pad(old_counts, (0, n_rows - len(old_counts)))
        new_counts = np.bincount(words, minlength=n_rows)
        ptr = np.zeros(n_rows + 1, dtype=np.int64)
        np.cumsum(old_counts + new_counts, out=ptr[1:])
        nnz = int(ptr[-1])
        entry = np.empty(nnz, dtype=np.int32)
        weight = np.empty(nnz, dtype=np.float32)
        # old postings: same offset within their row
        old_rows = np.repeat(np.arange(n_rows), old_counts)
        old_pos = ptr[old_rows] + (np.arange(len(old_rows)) - np.repeat(self._ptr[:-1], np.diff(self._ptr))
                                   if len(old_rows) else 0)
        entry[old_pos] = self._entry
        weight[old_pos] = self._weight
        # buffered postings: after the old ones of their row, in insertion order
        order = np.argsort(words, kind="stable")
        w_sorted = words[order]
        first_of_word = np.concatenate([[0], np.cumsum(new_counts)])[w_sorted]
        rank = np.arange(len(order)) - first_of_word
        pos = ptr[w_sorted] + old_counts[w_sorted] + rank
        entry[pos] = self._buf_entry.view()[order]
        weight[pos] = self._buf_weight.view()[order]
        self._ptr, self._entry, self._weight = ptr, entry, weight
        self._n_table = len(self._keys)
        for b in (self._buf_word, self._buf_entry, self._buf_weight):
            b.clear()

    def _scores(self, bow: BowVector) -> np.ndarray:
        """DBoW2's L1 score of every entry: sum over shared words of min(v_w, q_w)."""
        total = np.zeros(len(self._keys), dtype=np.float64)
        q_words = bow.word_ids.astype(np.int64)
        q_weights = bow.weights.astype(np.float32)
        if not len(q_words):
            return total
        n_rows = len(self._ptr) - 1
        inside = q_words < n_rows
        w, v = q_words[inside], q_weights[inside]
        starts = self._ptr[w]
        lens = self._ptr[w + 1] - starts
        n = int(lens.sum())
        if n:
            offsets = np.repeat(starts - (np.cumsum(lens) - lens), lens) + np.arange(n)
            total += np.bincount(self._entry[offsets],
                                 weights=np.minimum(self._weight[offsets], np.repeat(v, lens)),
                                 minlength=len(total))
        bw = self._buf_word.view()
        if len(bw):
            dense = np.zeros(max(int(q_words.max()), int(bw.max())) + 1, dtype=np.float32)
            dense[q_words] = q_weights
            contrib = np.minimum(self._buf_weight.view(), dense[bw])
            total += np.bincount(self._buf_entry.view(), weights=contrib, minlength=len(total))
        return total

    def postings_read(self, bow: BowVector) -> int:
        """How many postings a query of ``bow`` reads (its cost; for benchmarks)."""
        q_words = bow.word_ids.astype(np.int64)
        w = q_words[q_words < len(self._ptr) - 1]
        in_table = int((self._ptr[w + 1] - self._ptr[w]).sum())
        return in_table + int(np.isin(self._buf_word.view(), q_words).sum())

    def _buffer_scores(self, q_words: np.ndarray, q_weights: np.ndarray):
        """Entries of the append buffer sharing a word with the query, and their scores."""
        bw = self._buf_word.view()
        if not len(bw):
            return np.zeros(0, np.int64), np.zeros(0)
        dense = np.zeros(max(int(q_words.max()), int(bw.max())) + 1, dtype=np.float32)
        dense[q_words] = q_weights
        contrib = np.minimum(self._buf_weight.view(), dense[bw])
        total = np.bincount(self._buf_entry.view() - self._n_table, weights=contrib,
                            minlength=len(self._keys) - self._n_table)
        hit = np.flatnonzero(total)
        return hit + self._n_table, total[hit]

    def query(
        self,
        bow: BowVector,
        top_k: int,
        *,
        exclude: Callable[[Hashable], bool] | None = None,
        min_score: float = 0.0,
    ) -> list[tuple[Hashable, float]]:
        """The ``top_k`` best entries with L1 score >= ``min_score``, best first.

        Only entries sharing at least one word with ``bow`` can score above 0. ``exclude(key)``
        drops entries (e.g. the robot's own recent keyframes); ties keep insertion order.
        Exact (every posting list of the query's words is read) unless the database was made
        with ``shortlist_postings`` (:mod:`.shortlist`: bounded work, approximate ranking,
        exact scores).
        """
        if top_k <= 0 or not self._keys:
            self.last_postings = 0
            return []
        if self.shortlist_postings is not None:
            return self._query_shortlist(bow, top_k, exclude, min_score)
        self.last_postings = None  # every list of the query's words: see postings_read
        total = self._scores(bow)
        result: list[tuple[Hashable, float]] = []
        for i in best_first(total, min_score, top_k):
            key = self._keys[i]
            if exclude is not None and exclude(key):
                continue
            result.append((key, float(total[i])))
            if len(result) == top_k:
                break
        return result

    def _query_shortlist(self, bow, top_k, exclude, min_score):
        self.last_postings = 0
        if not len(bow.word_ids):
            return []
        q_words = bow.word_ids.astype(np.int64)
        q_weights = bow.weights.astype(np.float32)
        buf_idx, buf_scores = self._buffer_scores(q_words, q_weights)
        verdict: dict[int, bool] = {}

        def admitted(i: int) -> bool:
            if i not in verdict:
                verdict[i] = exclude is None or not exclude(self._keys[i])
            return verdict[i]

        cand, scores = np.zeros(0, np.int64), np.zeros(0)
        if self._n_table:
            search = Shortlist(self, q_words, q_weights)
            cand, scores = search.run(self.shortlist_postings, 4 * top_k + 16, admitted)
            self.last_postings = search.postings
        self.last_postings += self._buf_word.size
        idx, scores = np.concatenate([cand, buf_idx]), np.concatenate([scores, buf_scores])
        live = (scores > 0.0) & (scores >= min_score)
        idx, scores = idx[live], scores[live]
        ranked = ((int(idx[j]), float(scores[j])) for j in np.lexsort((idx, -scores)).tolist())
        best = itertools.islice(((i, s) for i, s in ranked if admitted(i)), top_k)
        return [(self._keys[i], s) for i, s in best]
