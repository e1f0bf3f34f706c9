"""``mrsim run`` tells a piped or logged user what it does; ``--quiet`` silences it; a terminal
keeps the progress bars and gets no stage lines."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios
from pathlib import Path

import numpy as np

from mrsim.prefetch import prefetch_features

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "scenarios" / "tiny.yaml"
STAGE = re.compile(r"^\[ *\d+\.\d s\] ")


def _run(tmp_path: Path, *extra: str, stderr=subprocess.PIPE, env=None):
    return subprocess.run(
        [sys.executable, "-m", "mrsim", "run", str(TINY), "--out", str(tmp_path / "out"),
         "--set", "duration_s=2", "--workers", "1", *extra],
        stdout=subprocess.PIPE, stderr=stderr, text=True, timeout=300, cwd=ROOT,
        env=env or os.environ.copy())


def test_a_pipe_gets_one_line_per_stage_and_quiet_gets_none(tmp_path):
    p = _run(tmp_path)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    assert lines and all(STAGE.match(line) for line in lines), p.stderr
    text = p.stderr
    assert "2 robots ready (synthetic:MH_01, synthetic:MH_02):" in text
    assert "features (brief256" in text  # extracted now (with counts) or all in the cache
    assert re.search(r"features \(brief256, rendering \+ describing\): \d+ keyframes of \d+ not "
                     r"in the cache|features \(brief256\): all \d+ keyframes in the cache", text)
    assert "simulating 2 robots over 2 s of data: done in" in text
    assert f"writing {tmp_path / 'out'}" in text
    q = _run(tmp_path, "--quiet")
    assert q.returncode == 0 and q.stderr == "" and q.stdout == ""


def test_a_terminal_keeps_the_bar_and_gets_no_stage_lines(tmp_path):
    """Cold (an empty cache of its own), so that there is a feature bar to see."""
    env = os.environ | {"MRSIM_CACHE": str(tmp_path / "cache")}
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 0 wide: no bar
    try:
        p = _run(tmp_path, "--set", "duration_s=1", stderr=slave, env=env)
        os.close(slave)
        slave = -1
        chunks = []
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:  # the other end is closed
                break
            if not data:
                break
            chunks.append(data)
    finally:
        if slave >= 0:
            os.close(slave)
        os.close(master)
    assert p.returncode == 0
    seen = b"".join(chunks).decode(errors="replace")
    assert "features:" in seen and "kf" in seen, seen  # tqdm's bar (desc "features", unit kf)
    assert not any(STAGE.match(line.strip("\r")) for line in seen.splitlines()), seen


class _Store:
    """A feature store whose extraction is counted (no rendering)."""

    def __init__(self, cached: set[int]):
        self.cached, self.got = cached, []

    def is_cached(self, i: int) -> bool:
        return i in self.cached

    def get(self, i: int) -> None:
        self.got.append(i)


class _Prepared:
    def __init__(self, store: _Store, frames: list[int], keyframes: list[int]):
        self.features, self.frames, self.keyframes = store, np.array(frames), keyframes


def test_prefetch_reports_every_keyframe_to_its_callback():
    store = _Store(cached={2})
    prepared = [_Prepared(store, list(range(10)), [0, 2, 4, 6]),
                _Prepared(store, list(range(10)), [4, 8])]
    calls = []
    n = prefetch_features(prepared, None, workers=1, on_progress=lambda d, t: calls.append((d, t)))
    assert n == 4 and sorted(store.got) == [0, 4, 6, 8]
    assert calls == [(0, 4), (1, 4), (2, 4), (3, 4), (4, 4)]
    store.cached.update(store.got)
    calls.clear()
    assert prefetch_features(prepared, None, on_progress=lambda d, t: calls.append((d, t))) == 0
    assert calls == []  # nothing to extract: no call (the run says "all in the cache")
