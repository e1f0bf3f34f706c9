"""Fill the feature cache for every keyframe before the simulation, in parallel when cold.

Keyframes are known in advance (the policies only read the odometry), so the expensive part of a
cold run (rendering + describing) is spread over worker processes; the simulation then reads the
cache. Workers open their own copy of each sequence from its source spec.

Where this process is itself one of many — a daemonic process (a Dask nanny's worker, a
multiprocessing pool worker, which may not have children) or any Dask worker (Dask's own
parallelism is the only level) — the features are extracted here, one after the other. Every
path computes each frame's features by the same function, so the results are identical.
"""

from __future__ import annotations

import os
import sys

import numpy as np

MIN_POOL_KEYFRAMES = 40  # fewer cold keyframes are extracted in this process (a pool costs more)
CHUNK_KEYFRAMES = 16  # keyframes per pool task


def die_with_parent(sig: int | None = None) -> None:
    """Pool-worker initializer: on Linux, ask the kernel to send this worker ``sig`` (default
    SIGTERM) when its parent dies (``mrsim run``/``sweep`` killed by a signal would otherwise
    leave it running)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM if sig is None else sig), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the parent was already gone before prctl took effect
        os._exit(1)


def nested_processes_allowed() -> bool:
    """Whether this process may start a pool of its own (see the module docstring)."""
    import multiprocessing

    return not multiprocessing.current_process().daemon and not in_dask_worker()


def in_dask_worker() -> bool:
    """Running inside a Dask worker (a task, in any of its threads)."""
    if "distributed" not in sys.modules:  # never imported: not a worker
        return False
    from distributed import get_worker

    try:
        get_worker()
    except ValueError:
        return False
    return True


def _pending(prepared) -> list[tuple[object, list[int]]]:
    seen: dict[int, tuple[object, set[int]]] = {}
    for p in prepared:
        idx = {int(p.frames[k]) for k in p.keyframes}
        store = p.features
        entry = seen.setdefault(id(store), (p, set()))
        entry[1].update(idx)
    out = []
    for p, idx in seen.values():
        todo = sorted(i for i in idx if not p.features.is_cached(i))
        if todo:
            out.append((p, todo))
    return out


def _init_worker() -> None:
    """Pool-worker initializer: end with the parent, and one OpenCV thread per worker (the
    pool is the parallelism; OpenCV's own threads would only contend with the other workers
    for the same cores: ~20 % more CPU per frame, for the same pixels)."""
    die_with_parent()
    import cv2

    cv2.setNumThreads(1)


_WORKER_STORES: dict = {}  # in a pool worker: one feature store per sequence, kept across tasks


def _worker_store(robot, base_dir, data_seed, appearance, descriptor, feature_spec):
    """This worker's store of the robot's sequence: opened (and the descriptor built) once per
    worker rather than once per task; one descriptor object serves all of the worker's stores."""
    import pickle

    key = pickle.dumps((robot, base_dir, data_seed, appearance, descriptor, feature_spec))
    store = _WORKER_STORES.get(key)
    if store is None:
        from mrsim.data.sources import open_robot_source
        from mrsim.robot.features import FeatureStore

        shared = next((s.descriptor for s in _WORKER_STORES.values()
                       if s.descriptor_name == descriptor and s.descriptor is not None), None)
        sequence = open_robot_source(robot, base_dir=base_dir, seed=data_seed,
                                     appearance=appearance)
        store = _WORKER_STORES[key] = FeatureStore(sequence, descriptor, feature_spec,
                                                   descriptor=shared)
    return store


def _worker(args) -> int:
    *opening, indices = args
    store = _worker_store(*opening)
    for i in indices:
        store.get(i)
    return len(indices)


def _progress(total: int, quiet: bool):
    if quiet or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="features", unit="kf", disable=not sys.stderr.isatty(),
                leave=False)


class _Both:
    """The tqdm bar (or None) and an ``on_progress(done, total)`` callback, updated together."""

    def __init__(self, bar, on_progress, total: int):
        self._bar, self._cb, self._total, self._done = bar, on_progress, total, 0
        on_progress(0, total)

    def update(self, n: int) -> None:
        self._done += n
        if self._bar is not None:
            self._bar.update(n)
        self._cb(self._done, self._total)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def prefetch_features(prepared, sc, *, workers: int | None = None, quiet: bool = True,
                      on_progress=None) -> int:
    """Extract every uncached keyframe's features; returns how many were extracted.

    ``workers`` processes (default ``$MRSIM_WORKERS``, else up to 4 cores) share a cold cache's
    work; in a daemonic process or a Dask worker there is one, this process. ``on_progress(done,
    total)``, if given, is called before the first keyframe and after each one (or each chunk)."""
    jobs = _pending(prepared)
    total = sum(len(t) for _, t in jobs)
    if total == 0:
        return 0
    from mrsim.cache import check_writable

    check_writable()  # one line now, not a traceback after the first keyframe
    bar = _progress(total, quiet)
    if on_progress is not None:
        bar = _Both(bar, on_progress, total)
    if not nested_processes_allowed():
        workers = 1
    elif workers is None:
        workers = int(os.environ.get("MRSIM_WORKERS", 0)) or min(os.cpu_count() or 1, 4)
    if workers <= 1 or total < MIN_POOL_KEYFRAMES:
        for p, todo in jobs:
            for i in todo:
                p.features.get(i)
                if bar:
                    bar.update(1)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        tasks = []
        for p, todo in jobs:  # small chunks (a worker opens each sequence once): even finish
            chunks = np.array_split(np.array(todo), -(-len(todo) // CHUNK_KEYFRAMES))
            for c in chunks:
                tasks.append((p.spec, sc.base_dir, sc.data_seed,
                              sc.world.appearance, sc.descriptor, sc.features,
                              [int(x) for x in c]))
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"),
                                 initializer=_init_worker) as pool:
            for fut in as_completed([pool.submit(_worker, t) for t in tasks]):
                n = fut.result()
                if bar:
                    bar.update(n)
    if bar:
        bar.close()
    return total
