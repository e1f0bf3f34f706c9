"""A Dask deployment on this machine, started the way users start one on a cluster.

``dask scheduler`` and ``dask worker ADDRESS --nworkers N --nthreads 1`` (nanny-managed,
daemonic worker processes) run as subprocesses, each in a process group of its own, so that
:meth:`LocalDeployment.stop` stops exactly the processes it started and their children, by
their ids. The tests and ``benchmarks/bench_sweep.py --scheduler`` use it::

    with LocalDeployment(tmp, env={"MRSIM_CACHE": str(cache)}) as dep:
        address = dep.start_scheduler()
        dep.start_workers(2)
        run_sweep(plan, out, scheduler=address)
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path

from mrsim.errors import MrsimError


def dask_command(kind: str) -> list[str]:
    """``dask scheduler`` / ``dask worker`` from this interpreter's environment: the ``dask``
    entry point next to ``sys.executable``, else ``python -m distributed.cli.dask_<kind>``."""
    entry = Path(sys.executable).with_name("dask")
    if entry.is_file() and os.access(entry, os.X_OK):
        return [str(entry), kind]
    return [sys.executable, "-m", f"distributed.cli.dask_{kind}"]


class LocalDeployment:
    """Scheduler and worker subprocesses under ``folder`` (logs, scheduler file, scratch)."""

    def __init__(self, folder: str | os.PathLike, env: Mapping[str, str] | None = None):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        root = str(Path(__file__).resolve().parents[2])  # workers import this very code
        path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
        self.env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": path, **(env or {})}
        self.address: str | None = None
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self._started: list[subprocess.Popen] = []
        self._descendants: dict[int, set[int]] = {}  # group leader pid -> pids seen under it
        self._nworkers: dict[int, int] = {}  # `dask worker` pid -> its --nworkers

    # --- starting -----------------------------------------------------------------------

    def _spawn(self, args: list[str], log_name: str, env: Mapping[str, str] | None = None):
        log = open(self.folder / log_name, "ab")  # noqa: SIM115 - the child keeps it open
        try:
            proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                    env={**self.env, **(env or {})}, cwd=self.folder,
                                    start_new_session=True)
        finally:
            log.close()
        self._started.append(proc)
        self._descendants[proc.pid] = set()
        return proc

    def start_scheduler(self, port: int = 0, timeout_s: float = 60.0,
                        idle_timeout_s: float | None = None) -> str:
        """Start ``dask scheduler`` (``port`` 0: any free port); returns its address. With
        ``idle_timeout_s`` it stops itself when idle that long (and its workers with it): a
        safety net should this process be killed before it can stop them."""
        info = self.folder / "scheduler.json"
        info.unlink(missing_ok=True)
        idle = ["--idle-timeout", f"{idle_timeout_s:g}s"] if idle_timeout_s else []
        self.scheduler = self._spawn(
            [*dask_command("scheduler"), "--host", "127.0.0.1", "--port", str(port),
             "--no-dashboard", "--scheduler-file", str(info), *idle], "scheduler.log")
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.address = json.loads(info.read_text())["address"]
                return self.address
            except (OSError, ValueError, KeyError):
                pass
            if self.scheduler.poll() is not None or time.monotonic() > deadline:
                raise MrsimError(f"dask scheduler did not start: see {self.folder / 'scheduler.log'}")
            time.sleep(0.1)

    def start_workers(self, nworkers: int, nthreads: int = 1, *, env: Mapping[str, str] | None = None,
                      name: str = "workers", wait_s: float | None = 120.0) -> subprocess.Popen:
        """Start ``dask worker ADDRESS --nworkers N --nthreads T`` (nanny); with ``wait_s``,
        wait until the scheduler has all the workers started so far."""
        if self.address is None:
            raise MrsimError("start the scheduler first")
        scratch = self.folder / f"scratch-{name}"
        proc = self._spawn(
            [*dask_command("worker"), self.address, "--nworkers", str(nworkers), "--nthreads",
             str(nthreads), "--no-dashboard", "--local-directory", str(scratch),
             "--host", "127.0.0.1"], f"{name}.log", env)
        self._nworkers[proc.pid] = nworkers
        self.workers.append(proc)
        if wait_s is not None:
            self.wait_for_workers(
                sum(self._nworkers[p.pid] for p in self.workers if p.poll() is None), wait_s)
        return proc

    def wait_for_workers(self, n: int, timeout_s: float = 120.0) -> None:
        from distributed import Client

        with Client(self.address, timeout="20s", set_as_default=False) as client:
            client.wait_for_workers(n, timeout=timeout_s)

    def worker_pids(self, group: subprocess.Popen | None = None) -> list[int]:
        """The worker processes (the nannies' children) of one ``dask worker`` or of all."""
        import psutil

        out = []
        for proc in [group] if group else self.workers:
            try:
                kids = psutil.Process(proc.pid).children(recursive=False)
            except psutil.NoSuchProcess:
                continue
            out += [k.pid for k in kids if _is_python_worker(k)]
        self._remember()
        return out

    # --- stopping -----------------------------------------------------------------------

    def _remember(self) -> None:
        import psutil

        for pid, seen in self._descendants.items():
            try:
                seen.update(c.pid for c in psutil.Process(pid).children(recursive=True))
            except psutil.NoSuchProcess:
                pass

    def kill(self, proc: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
        """Signal one started process and every process of its group (its children)."""
        self._remember()
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass
        if sig == signal.SIGKILL:
            proc.wait(timeout=30)

    def stop(self, grace_s: float = 3.0) -> list[int]:
        """Stop every process started here and their children (SIGTERM, then SIGKILL after
        ``grace_s``); returns the pids that were still alive."""
        import psutil

        self._remember()
        alive = []
        for proc in self._started:
            if proc.poll() is None:
                alive.append(proc.pid)
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except (ProcessLookupError, PermissionError):
                    pass
        deadline = time.monotonic() + grace_s
        for proc in self._started:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for proc in self._started:
            try:
                os.killpg(proc.pid, signal.SIGKILL)  # the group: stragglers of a dead leader too
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait(timeout=30)
        for pids in self._descendants.values():  # children that left the group (none expected)
            for pid in pids:
                try:
                    child = psutil.Process(pid)
                    if child.status() != psutil.STATUS_ZOMBIE:
                        alive.append(pid)
                        child.kill()
                except psutil.NoSuchProcess:
                    pass
        self.workers.clear()
        return alive

    def still_running(self, wait_s: float = 3.0) -> list[int]:
        """Pids started here (or seen as their children) still alive after ``wait_s``."""
        import psutil

        pids = [p.pid for p in self._started] + [c for s in self._descendants.values() for c in s]
        deadline = time.monotonic() + wait_s
        while True:
            out = []
            for pid in pids:
                try:
                    if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                        out.append(pid)
                except psutil.NoSuchProcess:
                    pass
            if not out or time.monotonic() > deadline:
                return out
            time.sleep(0.1)

    def __enter__(self) -> LocalDeployment:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _is_python_worker(proc) -> bool:
    """A nanny's worker process (not multiprocessing's resource tracker)."""
    try:
        return "resource_tracker" not in " ".join(proc.cmdline())
    except Exception:  # noqa: BLE001 - gone meanwhile
        return False
