"""The example plugin package, installed for real with ``pip install -e`` into a throwaway venv
(``--system-site-packages``: it sees mrsim's dependencies, the shared environment is not
touched), run in a short scenario (its vocabulary built by ``--build-vocab``) and in a two-run
sweep, then uninstalled and the venv removed. Slow: pip, a cold vocabulary, three runs."""

from __future__ import annotations

import csv
import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.mrsim.plugins_support import EXAMPLE, ROOT

pytestmark = pytest.mark.slow


def _installed_here() -> bool:
    return any(d.metadata["Name"] == "mrsim-plugin-example" for d in importlib.metadata.distributions())


def test_pip_installed_example_runs_a_scenario_and_a_sweep(tmp_path):
    assert not _installed_here()
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--system-site-packages",
                    str(venv)], check=True)
    py = str(venv / "bin" / "python")
    from mrsim.cache import cache_root

    cache = tmp_path / "cache"
    cache.mkdir()
    for part in ("synth-frames", "synth-world"):  # read the shared rendered frames
        if (cache_root() / part).is_dir():
            (cache / part).symlink_to(cache_root() / part)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MRSIM_CACHE": str(cache),
           "OMP_NUM_THREADS": "1"}

    def run(*args, check=True):
        proc = subprocess.run([py, *args], cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=1800)
        assert not check or proc.returncode == 0, (args, proc.stdout, proc.stderr)
        return proc

    try:
        run("-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index", "-e",
            str(EXAMPLE))
        listed = run("-m", "mrsim", "descriptors", "list").stdout
        assert any(line.startswith("rp64sift") and "mrsim-plugin-example 0.1.0" in line
                   for line in listed.splitlines())
        digest = run("-c", "from descriptors import default_registry as r; "
                           "print(r().info('rp64sift').digest)").stdout.strip()

        out = tmp_path / "run"
        proc = run("-m", "mrsim", "run", str(ROOT / "scenarios" / "tiny.yaml"), "--descriptor",
                   "rp64sift", "--build-vocab", "--link", "plugin:toy-radio:rate_kbps=256",
                   "--set", "keyframes.policy=stride", "--set", "duration_s=8", "--out", str(out))
        assert "no vocabulary for descriptor 'rp64sift' yet: building it" in proc.stdout
        s = json.loads((out / "summary.json").read_text())
        assert s["descriptor"] == "rp64sift" and s["link"]["package"] == "mrsim-plugin-example 0.1.0"
        assert all(r["keyframes"] == 33 for r in s["robots"])  # stride 5 over 8 s at 20 Hz
        assert list((cache / "vocab").rglob("*.npz")), "the vocabulary went into the cache"

        sweep = tmp_path / "sweep.yaml"
        sweep.write_text(
            f"name: plugin_sweep\nbase: {ROOT / 'scenarios' / 'tiny.yaml'}\n"
            "set:\n  descriptor: rp64sift\n  keyframes.policy: stride\n  duration_s: 8\n"
            "axes:\n  link: ['plugin:toy-radio:rate_kbps=128', 'plugin:toy-radio:rate_kbps=1000']\n")
        run("-m", "mrsim", "sweep", str(sweep), "--out", str(tmp_path / "sw"), "--workers", "1")
        rows = list(csv.DictReader((tmp_path / "sw" / "results.csv").open()))
        assert len(rows) == 2 and {r["descriptor"] for r in rows} == {"rp64sift"}
        records = [json.loads(p.read_text()) for p in (tmp_path / "sw" / "runs").glob("*/run.json")]
        assert len(records) == 2
        vocab_token = run("-c", "from mrsim.server.vocab_build import vocabulary_token as v; "
                                "print(v('rp64sift'))").stdout.strip()
        for rec in records:
            assert rec["assets"] == {"vocabulary": vocab_token, "weights": digest}
    finally:
        run("-m", "pip", "uninstall", "-y", "mrsim-plugin-example", check=False)
        gone = run("-m", "mrsim", "descriptors", "list", check=False).stdout
        shutil.rmtree(venv, ignore_errors=True)
    assert "rp64sift" not in gone and not venv.exists() and not _installed_here()
    assert not list(EXAMPLE.glob("*.egg-info")), "the editable build left files in examples/"
