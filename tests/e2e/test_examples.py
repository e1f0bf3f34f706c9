"""The Python API examples run, and print what their ``.out`` files say (SimPy's way of
keeping examples honest). After a deliberate change of the simulation's numbers, write the
files again: ``MRSIM_WRITE_GOLDEN=1 python -m pytest tests/e2e/test_examples.py``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "python_api"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))


def test_every_example_has_its_expected_output():
    assert [p.name for p in SCRIPTS] == ["run_one.py", "sweep_three.py"]
    for script in SCRIPTS:
        assert script.with_suffix(".out").is_file(), script.name


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_example_prints_its_golden_output(script, tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    out = subprocess.run([sys.executable, str(script), str(tmp_path / "out")],
                         capture_output=True, text=True, cwd=tmp_path, env=env,
                         timeout=3600)  # a hang guard: a cold cache on a busy machine is slow
    assert out.returncode == 0, out.stderr
    golden = script.with_suffix(".out")
    if os.environ.get("MRSIM_WRITE_GOLDEN"):
        golden.write_text(out.stdout)
    assert out.stdout == golden.read_text()
