"""Running a sweep: local worker processes or a Dask distributed cluster.

:func:`run_sweep` skips finished runs, hands the rest to a backend, commits each outcome into
the :class:`~mrsim.experiments.store.RunStore` as it arrives and keeps ``results.csv`` current.

- :class:`LocalBackend`: ``N`` worker processes (default: the number of cores). A run that kills
  its worker (a segfault, the OOM killer) is found by re-running the runs that were in flight
  one at a time; only the one that kills its worker alone is recorded as failed.
- :class:`~mrsim.experiments.dask_backend.DaskBackend`: an existing ``distributed`` scheduler.
  Workers run in a temporary folder of their own and send the run's files back, so no shared
  file system is needed; a lost scheduler connection resubmits the runs in flight.

Every task carries the client's project version (:mod:`mrsim.experiments.version`) and the
digests of its descriptor's vocabulary and weights; a worker whose own differ fails the run
with one line naming both.

Task types and :func:`execute` live in :mod:`mrsim.experiments.tasks`, which both backends
import (re-exported here).

The first run of each cache group (same descriptor, data and feature settings) runs before the
other runs of its group, so that the frames and features it caches are computed once and then
read by the rest (``$MRSIM_CACHE`` is shared by local workers; see experiments/README.md for
clusters).
"""

from __future__ import annotations

import collections
import io
import json
import os
import shutil
import sys
import tarfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from mrsim.errors import MrsimError
from mrsim.experiments.store import ERROR, SUMMARY, RunStore, result_row
from mrsim.experiments.sweep import SweepPlan
from mrsim.experiments.tasks import (  # noqa: F401 - re-exported: the executor's public names
    Assets, Lost, RunOutcome, RunTask, Runner, assets_by_descriptor, execute, scenario_assets,
    scenario_runner,
)

# --- worker set-up and backends ---------------------------------------------------------


def _worker_init(single_threaded: bool) -> None:
    """Local worker set-up: die with the sweep, and leave the other cores to the other workers."""
    if single_threaded:
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(1)
    import signal

    from mrsim.prefetch import die_with_parent

    die_with_parent(signal.SIGKILL)


class WorkerDied(Exception):
    """The process running a task disappeared (the task may or may not be the cause)."""


class LocalBackend:
    def __init__(self, runner: Runner, store: RunStore, workers: int):
        self.runner, self.store, self.workers = runner, store, max(1, int(workers))
        self._pool = None
        self._stages: dict = {}  # future -> stage folder

    def capacity(self) -> int:
        return self.workers

    def _ensure_pool(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("fork"),
                initializer=_worker_init, initargs=(self.workers > 1,),
            )
        return self._pool

    def submit(self, task: RunTask):
        from concurrent.futures import Future
        from concurrent.futures.process import BrokenProcessPool

        stage = self.store.new_stage(task.run_id)
        try:
            future = self._ensure_pool().submit(execute, task, self.runner, stage)
        except BrokenProcessPool as exc:  # died before we noticed: this task goes with the rest
            future = Future()
            future.set_exception(exc)
        self._stages[future] = stage
        return future

    def wait(self, futures: list) -> list:
        from concurrent.futures import FIRST_COMPLETED, wait

        return list(wait(futures, return_when=FIRST_COMPLETED).done)

    def outcome(self, future, task: RunTask) -> RunOutcome:
        from concurrent.futures.process import BrokenProcessPool

        stage = self._stages.pop(future)
        try:
            return future.result()
        except BrokenProcessPool:
            shutil.rmtree(stage, ignore_errors=True)
            self._discard_pool()
            raise WorkerDied() from None

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self, wait: bool = True) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=True)
            self._pool = None


def drive(backend, tasks: Iterable[RunTask], group_of: Callable[[RunTask], Any]) -> Iterator[
    tuple[RunTask, RunOutcome]
]:
    """Keep the backend busy; yield ``(task, outcome)`` as runs end.

    A group's first task runs before the rest of its group (it fills the caches they read).
    When a worker dies, the tasks that were in flight with it are retried one at a time
    ("suspects"): a task that kills its worker while running alone is the culprit and fails.
    A task the backend lost (:class:`Lost`) goes back to the front of the queue.
    """
    pending = collections.deque(tasks)
    suspects: collections.deque[RunTask] = collections.deque()
    warm: set = set()
    warming: set = set()
    inflight: dict = {}  # future -> (task, ran alone)
    while pending or suspects or inflight:
        capacity = backend.capacity()
        if suspects:
            if not inflight:
                task = suspects.popleft()
                inflight[backend.submit(task)] = (task, True)
        else:
            held = []
            while pending and len(inflight) < capacity:
                task = pending.popleft()
                group = group_of(task)
                if group not in warm:
                    if group in warming:
                        held.append(task)
                        continue
                    warming.add(group)
                inflight[backend.submit(task)] = (task, capacity == 1)
            pending.extendleft(reversed(held))
        lost = []
        done = backend.wait(list(inflight))
        for future in done:
            task, alone = inflight.pop(future)
            try:
                outcome = backend.outcome(future, task)
            except WorkerDied:
                lost.append((task, alone))
                continue
            except Lost:
                pending.appendleft(task)
                warming.discard(group_of(task))  # it warms its group again when resubmitted
                continue
            warm.add(group_of(task))
            yield task, outcome
        if lost:  # the pool went down: everything still in flight went with it
            for future in list(inflight):
                task, alone = inflight.pop(future)
                try:
                    outcome = backend.outcome(future, task)
                except WorkerDied:
                    lost.append((task, alone))
                    continue
                warm.add(group_of(task))
                yield task, outcome
            if len(lost) == 1 and lost[0][1]:
                task = lost[0][0]
                warm.add(group_of(task))
                yield task, RunOutcome(task.run_id, False, 0.0, error=(
                    "the worker process died while running this run (a crash or out of memory)"
                ))
            else:
                suspects.extend(task for task, _ in lost)


def cache_group(task: RunTask) -> str:
    """Runs that read the same cached frames and features."""
    sc = task.scenario.to_dict()
    key = {k: sc.get(k) for k in ("descriptor", "features", "data_seed", "keyframes")}
    key["sources"] = [r.get("source") for r in sc.get("robots", [])]
    return json.dumps(key, sort_keys=True, default=str)


# --- the sweep --------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepReport:
    total: int
    skipped: int  # finished before this invocation
    finished: int  # finished now
    failed: tuple[tuple[str, str], ...]  # (run id, one-line error)
    results: tuple[Path, ...]
    wall_s: float
    stale: int = 0  # finished earlier with other assets (vocabulary, weights): run again

    @property
    def ok(self) -> bool:
        return not self.failed


def run_sweep(
    plan: SweepPlan, out_dir: str | os.PathLike, *, workers: int | None = None,
    scheduler: str | None = None, force: bool = False, runner: Runner | None = None,
    assets: Assets | None = None, progress: TextIO | None = None, results_every_s: float = 2.0,
    scheduler_wait_s: float = 60.0,
) -> SweepReport:
    """Run every unfinished run of ``plan`` into ``out_dir``; see the module docstring.

    ``runner`` defaults to :func:`scenario_runner`, ``assets`` to :func:`scenario_assets` (a
    finished run whose recorded assets differ is stale and runs again), ``progress`` to
    ``sys.stderr``. With ``scheduler``, a lost connection or a scheduler without workers is
    waited for ``scheduler_wait_s``, then the sweep stops with a :class:`MrsimError`.
    """
    runner = runner or scenario_runner
    assets_of = assets_by_descriptor(assets or scenario_assets)
    from mrsim.experiments.progress import Progress
    from mrsim.experiments.version import project_version

    if scheduler:
        from mrsim.experiments.dask_backend import check_scheduler_address

        check_scheduler_address(scheduler)  # before anything is written
    t0 = time.perf_counter()
    project_version.cache_clear()  # the code as it is now (workers keep what they loaded)
    project = project_version()
    store = RunStore(out_dir)
    store.root.mkdir(parents=True, exist_ok=True)
    with store.locked():
        store.clean_stages()
        store.check_sweep(
            {**plan.spec.definition(), "n_runs": len(plan.runs),
             "run_ids": [r.run_id for r in plan.runs]},
            plan.fingerprint(), force=force,
        )
        rows: dict[str, dict] = {}
        todo = []
        stale = 0
        for run in plan.runs:
            run_assets = assets_of(run.scenario)
            if store.is_finished(run.run_id, run_assets):
                rows[run.run_id] = result_row(store.read(run.run_id))
            else:
                stale += store.is_finished(run.run_id)
                todo.append(RunTask(run.run_id, run.point.values, run.label, run.scenario,
                                    run_assets, project))
        order = [r.run_id for r in plan.runs]

        def write_results() -> tuple[Path, ...]:
            return tuple(store.write_results([rows[i] for i in order if i in rows]))

        results = write_results()
        failed: list[tuple[str, str]] = []
        backend = _backend(runner, store, workers, scheduler, scheduler_wait_s) if todo else None
        bar = Progress(len(plan.runs), done=len(rows), stale=stale, stream=progress or sys.stderr)
        if backend is not None:
            last_write = time.monotonic()
            completed = False
            ended = 0
            try:
                for task, outcome in drive(backend, todo, cache_group):
                    _commit(store, outcome)
                    ended += 1
                    if outcome.ok:
                        rows[task.run_id] = result_row(store.read(task.run_id))
                    else:
                        failed.append((task.run_id, outcome.error))
                    bar.update(task, outcome)
                    if time.monotonic() - last_write >= results_every_s:
                        results, last_write = write_results(), time.monotonic()
                completed = True
            except MrsimError as exc:  # e.g. the scheduler is gone for good
                raise MrsimError(
                    f"{exc}; {ended - len(failed)} runs finished now and are kept, "
                    f"{len(todo) - ended} did not run: run the same command again to finish them"
                ) from None
            finally:
                backend.close(wait=completed)
                bar.close()
                results = write_results()
    return SweepReport(
        total=len(plan.runs), skipped=len(plan.runs) - len(todo),
        finished=len(todo) - len(failed), failed=tuple(failed), results=results,
        wall_s=time.perf_counter() - t0, stale=stale,
    )


def _backend(runner: Runner, store: RunStore, workers: int | None, scheduler: str | None,
             wait_s: float):
    if scheduler:
        from mrsim.experiments.dask_backend import DaskBackend

        return DaskBackend(runner, scheduler, wait_s=wait_s)
    return LocalBackend(runner, store, workers or os.cpu_count() or 1)


def _commit(store: RunStore, outcome: RunOutcome) -> None:
    if outcome.stage:
        stage = Path(outcome.stage)
    else:
        stage = store.new_stage(outcome.run_id)
        if outcome.archive:
            with tarfile.open(fileobj=io.BytesIO(outcome.archive)) as tar:
                tar.extractall(stage, filter="data")
        else:  # the worker never ran it (e.g. killed): record why
            (stage / ERROR).write_text(outcome.error + "\n")
    if not outcome.ok:
        if not (stage / ERROR).is_file():
            (stage / ERROR).write_text(outcome.error + "\n")
        (stage / SUMMARY).unlink(missing_ok=True)  # a failed run is never "finished"
    store.commit(stage, outcome.run_id)
