"""Bag-of-words speed figures (prints; not a test).

- transform: ms to turn one keyframe's ~650 descriptors into a BoW vector, per shipped
  vocabulary;
- query: ms per database query (top 4) against databases of growing size, with how many
  entries the inverted index touched, the postings the query read and those of every list of
  its words (the exact query reads them all), next to a brute-force scoring of every entry;
  ``--shortlist N`` times the bounded approximate query (``BowDatabase(shortlist_postings=N)``)
  instead and says how often its top 4 equals the exact one (the entries here are random
  resamplings with no true revisit: their top scores are near-ties, so this is a worst case,
  not the loop recall; see the server runs for that);
- PnP verification and pose-graph costs are not here (see the report of the server issue).

Database entries are BoW vectors of 650 real descriptors resampled from 72 of the vocabulary's
training views (real word statistics, no rendering). The query reads the posting lists of its
~500 words: its cost is the postings it reads (about 5% of the entries per word with 10^4
words) plus one pass over a dense score array; no sort over the database.

    python benchmarks/bench_bow.py [--sizes 100,1000,3000,10000] [--queries 50]
        [--min-score 0.076] [--shortlist 20000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _pool(name: str, views_per_image: int) -> np.ndarray:
    from mrsim.server.vocab_build import VocabBuildSettings, training_descriptors

    return np.concatenate(training_descriptors(VocabBuildSettings(name, views_per_image=views_per_image)))


def _best_ms(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def bench_transform(names: list[str], repeats: int) -> dict[str, np.ndarray]:
    from mrsim.server.vocab_build import load_vocabulary

    pools = {}
    print(f"transform 650 descriptors -> BoW vector (best of {repeats})")
    for name in names:
        vocab = load_vocabulary(name)
        pool = _pool(name, 4)
        pools[name] = pool
        rows = pool[:650]
        ms = _best_ms(lambda v=vocab, x=rows: v.transform(x), repeats)
        print(f"  {name:9s} {vocab!r}: {ms:6.2f} ms")
    return pools


def bench_query(name: str, pool: np.ndarray, sizes: list[int], n_queries: int,
                min_score: float = 0.0, shortlist_postings: int | None = None) -> None:
    from mrsim.server.bow import BowDatabase, l1_score
    from mrsim.server.vocab_build import load_vocabulary

    vocab = load_vocabulary(name)
    rng = np.random.default_rng(0)

    def entry():
        return vocab.transform(pool[rng.choice(len(pool), 650, replace=False)])

    mode = "exact" if shortlist_postings is None else f"shortlist {shortlist_postings} postings"
    print(f"\nquery top-4 ({mode}, min_score {min_score}), {name} vocabulary ({vocab.n_words} words), "
          f"median of {n_queries} queries; read: postings the query read (shortlist: "
          f"lists + exact rescoring + buffer), scan: postings of every list, same: top-4 equal "
          f"to the exact query's")
    print(f"  {'entries':>8s} {'query ms':>9s} {'touched':>8s} {'read':>9s} {'scan':>9s} {'brute ms':>9s} {'same':>5s}")
    db = BowDatabase(shortlist_postings=shortlist_postings)
    exact = BowDatabase() if shortlist_postings is not None else db
    entries = []
    queries = [entry() for _ in range(n_queries)]
    for size in sizes:
        while len(db) < size:
            v = entry()
            if exact is not db:
                exact.add(len(db), v)
            db.add(len(db), v)
            entries.append(v)
        times, touched, read, postings, same = [], [], [], [], []
        for q in queries:
            t0 = time.perf_counter()
            got = db.query(q, 4, min_score=min_score)
            times.append(time.perf_counter() - t0)
            postings.append(db.postings_read(q))
            read.append(postings[-1] if db.last_postings is None else db.last_postings)
            same.append(got == exact.query(q, 4, min_score=min_score))
            touched.append(np.count_nonzero(db._scores(q)))
        sample = entries[: min(size, 500)]  # brute force, timed on 500 entries and scaled
        t0 = time.perf_counter()
        for v in sample:
            l1_score(queries[0], v)
        brute_ms = (time.perf_counter() - t0) * 1e3 * size / len(sample)
        print(
            f"  {size:8d} {np.median(times) * 1e3:9.2f} {np.median(touched) / size:8.0%} "
            f"{np.median(read):9.0f} {np.median(postings):9.0f} {brute_ms:9.1f} {np.mean(same):5.0%}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="100,1000,3000,10000")
    parser.add_argument("--queries", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--min-score", type=float, default=0.0, help="the query's min_score")
    parser.add_argument("--shortlist", type=int, default=None,
                        help="bounded approximate query: postings of the rarest lists it reads")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    pools = bench_transform(["brief256", "orb256", "sift128"], args.repeats)
    bench_query("brief256", pools["brief256"], sizes, args.queries, args.min_score, args.shortlist)


if __name__ == "__main__":
    main()
