"""Running a sweep's runs on an existing Dask distributed scheduler (``--scheduler ADDRESS``).

The client side (:class:`DaskBackend`) submits one task per run; the worker side
(:func:`execute_remote`) runs it in a private folder under the Dask worker's own scratch
directory (which Dask clears when a killed worker's replacement starts) and sends the run's
files back as a tar archive, so workers need no access to the results folder.

Faults: a worker that dies mid-run is Dask's business (the nanny restarts it and the scheduler
runs the task again elsewhere; after ``distributed.scheduler.allowed-failures`` deaths the run
fails with one line). A run Dask loses with a broken connection (the scheduler restarted, the
network went away) is submitted again once the client is connected again, to the same address,
within ``wait_s`` (up to :data:`MAX_LOST` times per run). Dask workers shut down with their
scheduler, so a restarted scheduler has none until they are started again: after ``wait_s``
without workers, or without a connection, the sweep stops with one line (the finished runs are
kept; running the same command again finishes the rest).
"""

from __future__ import annotations

import io
import logging
import re
import tarfile
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from mrsim.errors import ConfigError, MrsimError
from mrsim.experiments.tasks import Lost, RunOutcome, RunTask, Runner, execute

SCHEMES = ("tcp", "tls", "ucx", "ws", "wss", "inproc")  # distributed.comm's backends
MAX_LOST = 3  # times Dask may lose one run (connection losses) before it counts as failed
_HOST_PORT = re.compile(r"^(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


def check_scheduler_address(address: str) -> str:
    """``address`` if it is ``SCHEME://HOST:PORT`` (``inproc://...`` for in-process
    schedulers), else a ConfigError naming what is allowed."""
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    example = "e.g. tcp://10.0.0.5:8786"
    if not sep:
        raise ConfigError(
            f"--scheduler '{address}': expected SCHEME://HOST:PORT with SCHEME one of "
            f"{', '.join(SCHEMES)} ({example})"
        )
    if scheme not in SCHEMES:
        raise ConfigError(
            f"--scheduler '{address}': unknown scheme '{scheme}'; allowed: {', '.join(SCHEMES)} "
            f"({example})"
        )
    if scheme == "inproc":
        if not rest:
            raise ConfigError(f"--scheduler '{address}': an inproc:// address names a scheduler")
        return text
    m = _HOST_PORT.match(rest)
    if not m or not 1 <= int(m.group(1)) <= 65535:
        raise ConfigError(
            f"--scheduler '{address}': expected {scheme}://HOST:PORT with PORT in 1..65535 "
            f"({example})"
        )
    return text


# --- worker side ------------------------------------------------------------------------


def execute_remote(task: RunTask, runner: Runner) -> RunOutcome:
    """Run one task in a private temporary folder and return its files as a tar archive."""
    with tempfile.TemporaryDirectory(prefix=f"mrsim-{task.run_id}-", dir=_scratch()) as d:
        outcome = execute(task, runner, Path(d))
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as tar:
            for p in sorted(Path(d).rglob("*")):
                tar.add(p, arcname=str(p.relative_to(d)), recursive=False)
    return replace(outcome, stage=None, archive=buf.getvalue())


def _scratch() -> str | None:
    """The Dask worker's own directory (cleared by Dask after a crash), else the system's."""
    try:
        from distributed import get_worker

        return get_worker().local_directory
    except (ImportError, ValueError, AttributeError):
        return None


# --- client side ------------------------------------------------------------------------


class DaskBackend:
    def __init__(self, runner: Runner, address: str, connect_timeout_s: float = 5.0,
                 wait_s: float = 60.0):
        """``wait_s``: how long to wait for a lost scheduler connection to come back, or for
        a scheduler without workers to get some, before the sweep stops with one line."""
        self.runner = runner
        self.address = check_scheduler_address(address)
        self.wait_s = wait_s
        # Dask's client-side tracebacks about a lost connection stay out of the terminal
        # while the sweep runs: the sweep says in one line what happened
        self._log = logging.getLogger("distributed")
        self._log_level = self._log.level
        self._log.setLevel(logging.CRITICAL)
        try:
            self.client = self._connect(connect_timeout_s)
        except BaseException:
            self._log.setLevel(self._log_level)
            raise
        self._no_workers_since: float | None = None
        self._losses: dict[str, int] = {}

    def _connect(self, timeout_s: float):
        from distributed import Client

        try:
            return Client(self.address, timeout=f"{timeout_s}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise MrsimError(
                f"--scheduler {self.address}: cannot reach a Dask scheduler within "
                f"{timeout_s:g} s ({why})"
            ) from None

    def _ensure_connected(self) -> None:
        """Wait (up to ``wait_s``) for the client to be connected again, reconnecting it
        ourselves once Dask's own attempt has given up."""
        if self.client.status == "running":
            return
        deadline = time.monotonic() + self.wait_s
        while time.monotonic() < deadline:
            if self.client.status == "running":
                return
            if self.client.status in ("closed", "closing", "failed"):
                try:
                    self.client = self._connect(min(5.0, max(0.5, deadline - time.monotonic())))
                    return
                except MrsimError:
                    pass
            time.sleep(0.5)
        raise MrsimError(
            f"--scheduler {self.address}: lost the connection to the Dask scheduler and could "
            f"not reconnect within {self.wait_s:g} s"
        )

    def capacity(self) -> int:
        self._ensure_connected()
        try:
            return max(1, sum(self.client.nthreads().values()))
        except (OSError, TimeoutError):
            return 1  # lost meanwhile: the next wait() finds out

    def submit(self, task: RunTask):
        self._ensure_connected()
        return self.client.submit(
            execute_remote, task, self.runner, key=f"mrsim-run-{task.run_id}", pure=False
        )

    def wait(self, futures: list) -> list:
        from distributed import wait
        from distributed.utils import CancelledError

        while True:
            if self.client.status != "running":
                return list(futures)  # every future went with the connection: outcome() says so
            try:
                with self.client.as_current():
                    return list(wait(futures, timeout=2, return_when="FIRST_COMPLETED").done)
            except CancelledError:  # cancelled with a lost connection: outcome() sorts them
                return list(futures)
            except TimeoutError:
                self._check_workers()

    def _check_workers(self) -> None:
        """Stop with one line when the scheduler has had no workers for ``wait_s`` (Dask
        workers shut down when their scheduler goes away; a new one starts without any)."""
        try:
            n = len(self.client.nthreads())
        except (OSError, TimeoutError):
            return  # the connection went: wait() and _ensure_connected() deal with it
        now = time.monotonic()
        if n:
            self._no_workers_since = None
        elif self._no_workers_since is None:
            self._no_workers_since = now
        elif now - self._no_workers_since > self.wait_s:
            raise MrsimError(
                f"--scheduler {self.address}: the Dask scheduler has had no workers for "
                f"{self.wait_s:g} s (start them with `dask worker {self.address}`)"
            )

    def outcome(self, future, task: RunTask) -> RunOutcome:
        """The run's outcome; :class:`Lost` when Dask lost it (it is submitted again, up to
        :data:`MAX_LOST` times). :func:`execute_remote` reports a failing run as an outcome,
        so an exception here comes from Dask: a worker that died each time it ran the run
        (KilledWorker), a task it could not unpickle (the run failed), or a connection that
        went (the run was lost)."""
        if future.status not in ("finished", "error"):  # cancelled with the lost connection
            return self._lost(task, "the connection to the Dask scheduler was lost")
        try:
            return future.result()
        except (OSError, TimeoutError) as exc:  # CommClosedError: the result went with a worker
            return self._lost(task, _one_line(exc))
        except Exception as exc:  # noqa: BLE001 - the run failed (as far as Dask could tell)
            if type(exc).__name__ == "KilledWorker":
                return RunOutcome(task.run_id, False, 0.0, error=(
                    "KilledWorker: the Dask worker process died each time it ran this run "
                    "(a crash or out of memory; see the workers' logs)"))
            return RunOutcome(task.run_id, False, 0.0, error=_one_line(exc))

    def _lost(self, task: RunTask, why: str) -> RunOutcome:
        self._losses[task.run_id] = n = self._losses.get(task.run_id, 0) + 1
        if n > MAX_LOST:
            return RunOutcome(task.run_id, False, 0.0, error=f"lost {n} times by Dask ({why})")
        raise Lost()

    def close(self, wait: bool = True) -> None:
        try:
            self.client.close(timeout=5)
        except (OSError, TimeoutError):
            pass  # the scheduler is gone: nothing to close there
        finally:
            self._log.setLevel(self._log_level)


def _one_line(exc: BaseException) -> str:
    """``Type: message`` on one line, with the cause when Dask wraps one (``Error during
    deserialization of the task graph ... (ModuleNotFoundError: No module named 'x')``)."""
    line = f"{type(exc).__name__}: {exc}".splitlines()[0]
    cause = exc.__cause__
    if cause is not None:
        line += f" ({type(cause).__name__}: {str(cause).splitlines()[0] if str(cause) else ''})"
    return line
