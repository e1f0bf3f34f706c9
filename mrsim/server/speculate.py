"""A keyframe's loop candidates verified in threads, committed in their original order.

The server verifies a keyframe's candidates (at most ``top_k``) best first, one after the other;
each verification with enough matches draws one permutation from the server's generator, and
whether a later candidate is verified at all depends on the earlier results (one loop per kind).
:class:`Speculation` runs, in a thread pool (OpenCV's matcher and PnP-RANSAC release the GIL),
the matching of every candidate and the PnP-RANSAC each would run if every earlier candidate
were verified too, its permutation drawn from a copy of the generator. The server then walks
the candidates exactly as before and asks :meth:`Speculation.result` for each one it verifies:
the permutation is drawn from the server's own generator, at the same point as ever, and the
speculative result is used only when that permutation equals the one speculated (else the PnP
runs again). Results and the generator's state are therefore the sequential ones, bit for bit;
a wrong guess costs time, never a different answer. Only OpenCV's estimators are run ahead:
PoseLib's verifications are cheaper than the hand-off (:func:`default_workers`).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

from mrsim.server.verify import LoopCandidateResult, Matches, draw_order

MatchFn = Callable[[object], Matches]
SolveFn = Callable[[object, Matches, "np.ndarray | None"], LoopCandidateResult]

_POOL: ThreadPoolExecutor | None = None


def _forget_pool_in_child() -> None:
    """A forked child (a sweep's process-pool worker) inherits the pool object but none of its
    threads: work submitted to it would wait for ever. The child makes its own."""
    global _POOL
    _POOL = None


os.register_at_fork(after_in_child=_forget_pool_in_child)


def default_workers(pnp_method: str) -> int:
    """Threads for verification: the cores this process may use, at most 2 (top_k is small),
    for OpenCV's estimators (~5 ms a call: 300 hypotheses); 1 (in sequence) for PoseLib's,
    whose 0.2-0.8 ms a call is less than handing the work to a thread and back costs the main
    thread (warm mh123 unlimited ~17 -> ~14 s wall, ten robots 99.3 -> 78.9 s, in sequence)."""
    if pnp_method == "poselib":
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(2, cores))


def shared_pool(workers: int) -> ThreadPoolExecutor | None:
    """One process-wide pool (servers come and go within a sweep worker); None for 1 worker."""
    global _POOL
    if workers <= 1:
        return None
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="mrsim-verify")
    return _POOL


_GHOSTS = threading.local()  # per thread: servers of an in-process sweep run in several threads


def _ghost(rng: np.random.Generator) -> np.random.Generator:
    """A generator in ``rng``'s state, drawing apart from it (reused: a fresh bit generator
    costs an entropy read; one per thread, as each server speculates in its own thread)."""
    kind = type(rng.bit_generator)
    ghosts = _GHOSTS.__dict__.setdefault("by_kind", {})
    ghost = ghosts.get(kind)
    if ghost is None:
        ghost = ghosts[kind] = np.random.Generator(kind(0))
    ghost.bit_generator.state = rng.bit_generator.state
    return ghost


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and bool(np.array_equal(a, b))


class Speculation:
    """The verifications of ``items`` (in candidate order), started ahead in ``pool``.

    ``match(item)`` and ``solve(item, matches, order)`` must be pure (no shared state, no
    generator); ``rng`` is only copied here. A None item is one the caller never verifies
    (it is skipped, as it would be in sequence). Without a pool nothing runs ahead.
    """

    def __init__(self, items: Sequence, match: MatchFn, solve: SolveFn, rng: np.random.Generator,
                 min_inliers: int, pool: ThreadPoolExecutor | None):
        self._items = list(items)
        self._match_fn, self._solve_fn = match, solve
        self._min_inliers = min_inliers
        self._matches: list[Future | None] = [None] * len(self._items)
        self._guess: list[tuple[np.ndarray | None, Future] | None] = [None] * len(self._items)
        self.hits = self.misses = 0
        if pool is None or not any(it is not None for it in self._items):
            return
        self._matches = [None if it is None else pool.submit(match, it) for it in self._items]
        ghost = _ghost(rng)  # draws as the server's generator would if all are verified
        for i, it in enumerate(self._items):
            if it is None:
                continue
            m = self._matches[i].result()
            order = draw_order(m, ghost, min_inliers)
            self._guess[i] = (order, pool.submit(solve, it, m, order))

    def result(self, i: int, rng: np.random.Generator) -> LoopCandidateResult:
        """Verify item ``i`` now, drawing its permutation from ``rng`` (the server's)."""
        fut = self._matches[i]
        m = fut.result() if fut is not None else self._match_fn(self._items[i])
        order = draw_order(m, rng, self._min_inliers)
        guess = self._guess[i]
        if guess is not None and _same(order, guess[0]):
            self.hits += 1
            return guess[1].result()
        self.misses += guess is not None
        return self._solve_fn(self._items[i], m, order)
