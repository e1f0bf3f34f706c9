"""What a long command tells its user while it works, when no terminal shows a progress bar.

On a terminal the progress bars (tqdm) say it. Piped or redirected (tqdm is off without a TTY),
``Feedback`` prints one line per stage and, during a long count (keyframes rendered and
described), a line at most every ``interval_s`` with the count, the rate and an estimate of the
time left; a long stage without a count says every ``interval_s`` that it is still working.
``quiet`` prints nothing. Lines go to ``stream`` (stderr by default), each prefixed with the time
since the command started, and are flushed at once so that a log shows them as they happen.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

INTERVAL_S = 10.0  # at most one progress line per stage this often


def format_eta(seconds: float | None) -> str:
    """``1h02m``, ``3m05s``, ``42s``; ``?`` when unknown."""
    if seconds is None:
        return "?"
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


def is_terminal(stream: TextIO) -> bool:
    return bool(getattr(stream, "isatty", lambda: False)())


class Feedback:
    """Stage and progress lines for a stream that is not a terminal (see the module docstring).

    ``enabled`` is False when ``quiet`` or when ``stream`` is a terminal (the bars speak there);
    every method is then a no-op, so callers never test for it."""

    def __init__(self, stream: TextIO | None = None, *, quiet: bool = False,
                 interval_s: float = INTERVAL_S, clock: Callable[[], float] = time.monotonic):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = not quiet and not is_terminal(self.stream)
        self.interval_s = interval_s
        self._clock = clock
        self._t0 = clock()
        self._lock = threading.Lock()

    @classmethod
    def silent(cls) -> Feedback:
        return cls(quiet=True)

    def say(self, text: str) -> None:
        """One line, prefixed with the time since the start."""
        if not self.enabled:
            return
        with self._lock:
            print(f"[{self._clock() - self._t0:7.1f} s] {text}", file=self.stream, flush=True)

    stage = say

    def counter(self, what: str, unit: str, note: str = "") -> Callable[[int, int], None]:
        """A ``progress(done, total)`` callback for a count of ``unit``: a first line (``what:
        total unit`` and ``note``) at the first call, then at most one every ``interval_s``, and
        a last one at the total."""
        state = {"t0": None, "last": -float("inf")}

        def progress(done: int, total: int) -> None:
            if not self.enabled:
                return
            now = self._clock()
            if state["t0"] is None:
                state["t0"] = now
                self.say(f"{what}: {total} {unit}{note}")
                state["last"] = now
                if done == 0:
                    return
            elapsed = now - state["t0"]
            if done >= total:
                rate = f", {done / elapsed:.1f} {unit}/s" if elapsed > 0 else ""
                self.say(f"{what}: {done}/{total} {unit} done in {elapsed:.1f} s{rate}")
                return
            if now - state["last"] < self.interval_s:
                return
            state["last"] = now
            left = elapsed / done * (total - done) if done else None
            rate = f"{done / elapsed:.1f} {unit}/s, " if done and elapsed > 0 else ""
            self.say(f"{what}: {done}/{total} {unit} ({100 * done / total:.0f} %), {rate}"
                     f"about {format_eta(left)} left")

        return progress

    @contextmanager
    def working(self, text: str) -> Iterator[None]:
        """A stage without a count: its line, ``still <text>`` every ``interval_s`` from a
        background thread, and how long it took."""
        if not self.enabled:
            yield
            return
        self.say(text)
        t0 = self._clock()
        stop = threading.Event()

        def beat() -> None:
            while not stop.wait(self.interval_s):
                self.say(f"still {text} ({format_eta(self._clock() - t0)} so far)")

        thread = threading.Thread(target=beat, name="mrsim-feedback", daemon=True)
        thread.start()
        try:
            yield
        finally:
            stop.set()
            thread.join()
        self.say(f"{text}: done in {self._clock() - t0:.1f} s")
