"""The bounded shortlist query (mrsim.server.bow.shortlist) against the exact scan."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrsim.server.bow import BowDatabase, BowVector


def _zipf_bow(rng, n_words=400, size=60):
    """Word frequencies like a vocabulary's: a few common words, many rare ones."""
    words = np.unique(np.minimum(rng.zipf(1.3, size), n_words) - 1 + rng.integers(0, 3, size))
    weights = rng.random(len(words)) + 0.05
    # quantised weights make exact ties between entries common
    weights = np.round(weights / weights.sum() * 64) / 64 + 1e-3
    return BowVector(words.astype(np.int32), weights / weights.sum())


def _pair(rng, merge_postings, budget, n=300, **kw):
    exact, short = BowDatabase(merge_postings), BowDatabase(merge_postings, shortlist_postings=budget)
    entries = [_zipf_bow(rng, **kw) for _ in range(n)]
    for i, v in enumerate(entries):
        exact.add(i, v)
        short.add(i, v)
    return exact, short, entries


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([7, 3000, 50_000]), st.integers(1, 6),
       st.sampled_from([0.0, 0.05, 0.2]), st.integers(0, 3))
def test_shortlist_reading_every_list_is_the_exact_query(seed, merge_postings, top_k, min_score,
                                                         excl_mod):
    """Same keys, order (ties too) and float scores when the budget covers every list."""
    rng = np.random.default_rng(seed)
    exact, short, entries = _pair(rng, merge_postings, 10**9)
    exclude = None if excl_mod == 0 else (lambda key: key % 4 < excl_mod)
    for q in [_zipf_bow(rng)] + [entries[int(j)] for j in rng.integers(0, 300, 3)]:
        want = exact.query(q, top_k, exclude=exclude, min_score=min_score)
        assert short.query(q, top_k, exclude=exclude, min_score=min_score) == want


def test_shortlist_reads_a_bounded_number_of_postings():
    rng = np.random.default_rng(4)
    exact, short, entries = _pair(rng, 5000, 2000, n=3000, n_words=2000, size=200)
    q = entries[17]
    got = short.query(q, 3, exclude=lambda key: key == 5)
    assert got[0] == (17, pytest.approx(1.0)) and all(k != 5 for k, _ in got)
    # the rarest lists (<= 2000 postings), 28 exact rescorings, the append buffer
    assert short.last_postings <= 2000 + 28 * 200 + 5000 < exact.postings_read(q)
    scores = dict(exact.query(q, 3000))
    assert all(s == scores[k] for k, s in got)  # the scores it reports are the scan's, bit for bit


def test_the_server_field_reaches_the_database_and_leaves_run_ids_alone(monkeypatch, tmp_path):
    """``server.bow_shortlist_postings`` (0: exact) is what the server's database reads with; at
    its default it is left out of the config hash, so every stored run keeps its id."""
    from pathlib import Path

    import mrsim
    from mrsim.server import bow

    tiny = Path(__file__).resolve().parents[3] / "scenarios" / "tiny.yaml"
    exact = mrsim.load_scenario(tiny)
    short = mrsim.load_scenario(tiny, overrides={"server.bow_shortlist_postings": 500})
    assert exact.server.bow_shortlist_postings == 0 and short.server.bow_shortlist_postings == 500
    assert exact.config_hash() == mrsim.load_scenario(tiny, overrides={
        "server.bow_shortlist_postings": 0}).config_hash() != short.config_hash()
    made = []

    class Recording(bow.BowDatabase):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self.shortlist_postings)

    monkeypatch.setattr(bow, "BowDatabase", Recording)
    result = mrsim.run_scenario(short, tmp_path / "run")
    assert made == [500]
    assert result.summary.loops_accepted > 0
