"""Test support for plugins: a fake installed distribution (a ``.dist-info`` folder with its
entry points, and its modules) that Python finds once its folder is on ``sys.path`` or
``PYTHONPATH``; nothing is installed into the shared environment."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "plugin_example"


class Overtaking:
    """A broken link model: every second message takes a shortcut, overtaking the one before."""

    rate_bps = None

    def __init__(self, args, rng):
        self.n = 0

    def transmit(self, t_send_s, size_bytes):
        from netmodels.plugins import Transmission

        self.n += 1
        delay = 0.001 if self.n % 2 == 0 else 0.5
        return Transmission(t_send_s, t_send_s + delay, size_bytes)


def write_dist(root: Path, name: str, version: str, entry_points: dict[str, dict[str, str]],
               modules: dict[str, str]) -> Path:
    """``root`` with ``<name>-<version>.dist-info`` and each ``module -> source``."""
    root.mkdir(parents=True, exist_ok=True)
    info = root / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = []
    for group, entries in entry_points.items():
        lines.append(f"[{group}]")
        lines += [f"{k} = {v}" for k, v in entries.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    for module, source in modules.items():
        (root / f"{module}.py").write_text(textwrap.dedent(source))
    return root


def mrsim_cli(*args: str, paths: list[Path] = (), env: dict | None = None, timeout: float = 600
              ) -> subprocess.CompletedProcess:
    """``python -m mrsim ARGS`` in a fresh process that sees ``paths`` (fake distributions)."""
    full = {**os.environ, **(env or {})}
    full["PYTHONPATH"] = os.pathsep.join([*map(str, paths), str(ROOT)])
    return subprocess.run([sys.executable, "-m", "mrsim", *args], cwd=ROOT, env=full,
                          capture_output=True, text=True, timeout=timeout)


def assert_one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit status 1, one line on stderr containing every needle, no traceback."""
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]
