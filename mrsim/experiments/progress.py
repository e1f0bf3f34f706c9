"""Sweep progress: a tqdm bar on a terminal; otherwise one plain line per finished run, and a
``still running`` line when no run has finished for ``heartbeat_s`` (a cold first run takes
minutes)."""

from __future__ import annotations

import threading
import time
from typing import Any, TextIO

from mrsim.feedback import format_eta, is_terminal

__all__ = ["HEARTBEAT_S", "Progress", "format_eta"]

HEARTBEAT_S = 30.0


class Progress:
    """Runs done / total, failures and ETA; ``done`` counts runs finished before this start."""

    def __init__(self, total: int, *, done: int = 0, stale: int = 0, stream: TextIO,
                 heartbeat_s: float = HEARTBEAT_S):
        self.total, self.done, self.failed = total, done, 0
        self._first_done = done
        self._t0 = self._last = time.monotonic()
        self._stream = stream
        self._bar = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._beat = None
        if total > done and is_terminal(stream):
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, unit="run", desc="sweep",
                             file=stream, dynamic_ncols=True)
            return
        again = f" ({stale} again: their vocabulary or weights changed)" if stale else ""
        self._print(f"sweep: {total} runs, {done} already finished, {total - done} to run{again}")
        if total > done:
            self._beat = threading.Thread(target=self._heartbeat, args=(heartbeat_s,),
                                          name="sweep-heartbeat", daemon=True)
            self._beat.start()

    def _print(self, line: str) -> None:
        with self._lock:
            print(line, file=self._stream, flush=True)
            self._last = time.monotonic()

    def _heartbeat(self, every_s: float) -> None:
        while not self._stop.wait(max(0.05, every_s - (time.monotonic() - self._last))):
            quiet_s = time.monotonic() - self._last
            if quiet_s >= every_s:
                self._print(f"[{self.done}/{self.total}] still running: "
                            f"{format_eta(time.monotonic() - self._t0)} since the start, none "
                            f"finished in the last {format_eta(quiet_s)} | eta "
                            f"{format_eta(self.eta_s())}")

    def eta_s(self) -> float | None:
        new = self.done - self._first_done
        if new <= 0:
            return None
        return (time.monotonic() - self._t0) / new * (self.total - self.done)

    def update(self, task: Any, outcome: Any) -> None:
        from mrsim.experiments.sweep import RunPoint

        self.done += 1
        self.failed += 0 if outcome.ok else 1
        if self._bar is not None:
            self._bar.set_postfix(failed=self.failed, refresh=False)
            self._bar.update(1)
            if not outcome.ok:
                self._bar.write(f"FAILED {task.run_id}: {outcome.error}", file=self._stream)
            return
        status = "ok    " if outcome.ok else "FAILED"
        what = RunPoint(task.point).describe()
        line = (f"[{self.done}/{self.total}] {status} {task.run_id} {what} "
                f"({outcome.wall_s:.1f} s) | failed {self.failed} | eta {format_eta(self.eta_s())}")
        if not outcome.ok:
            line += f"\n    {outcome.error}"
        self._print(line)

    def close(self) -> None:
        self._stop.set()
        if self._beat is not None:
            self._beat.join()
        if self._bar is not None:
            self._bar.close()
