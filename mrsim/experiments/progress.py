"""Sweep progress: a tqdm bar on a terminal, one plain line per finished run otherwise."""

from __future__ import annotations

import time
from typing import Any, TextIO

from mrsim.experiments.sweep import RunPoint


def format_eta(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


class Progress:
    """Runs done / total, failures and ETA; ``done`` counts runs finished before this start."""

    def __init__(self, total: int, *, done: int = 0, stale: int = 0, stream: TextIO):
        self.total, self.done, self.failed = total, done, 0
        self._first_done = done
        self._t0 = time.monotonic()
        self._stream = stream
        self._bar = None
        if total > done and getattr(stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, unit="run", desc="sweep",
                             file=stream, dynamic_ncols=True)
        else:
            again = f" ({stale} again: their vocabulary or weights changed)" if stale else ""
            print(f"sweep: {total} runs, {done} already finished, {total - done} to run{again}",
                  file=stream, flush=True)

    def eta_s(self) -> float | None:
        new = self.done - self._first_done
        if new <= 0:
            return None
        return (time.monotonic() - self._t0) / new * (self.total - self.done)

    def update(self, task: Any, outcome: Any) -> None:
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
        print(line, file=self._stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
