"""Issue 13's study definitions run as they are: every run of experiments/strategies*.yaml
resolves to a valid scenario, and the extreme cells (slowest link, two-stage, quantised,
student64; the rendezvous windows) run end to end for a few seconds (slow: planning the 324
runs alone takes ~10-25 s here)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXP = ROOT / "experiments"
COUNTS = {"strategies": 324, "strategies_rendezvous": 54, "strategies_targets": 24,
          "strategies_targets_brief256": 12, "strategies_reduced": 18,
          "strategies_rendezvous_reduced": 3}


def _plan(name: str):
    from mrsim.experiments.sweep import load_sweep, plan_sweep

    spec = load_sweep(EXP / f"{name}.yaml")
    return spec, plan_sweep(spec)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COUNTS))
def test_every_run_of_the_study_resolves(name):
    _, plan = _plan(name)
    assert len(plan.runs) == COUNTS[name] and plan.duplicates == 0


def _cell(plan, **want):
    for run in plan.runs:
        if all(run.point.get(k) == v for k, v in want.items()):
            return run
    raise AssertionError(f"no run with {want}")


@pytest.mark.slow
@pytest.mark.parametrize("name, want", [
    ("strategies", {"strategy": "two-stage", "compression": "quantised", "link": "32kbps",
                    "descriptor": "student64", "seed": 3}),
    ("strategies", {"strategy": "adaptive", "compression": "lossless", "link": "32kbps",
                    "descriptor": "brief256", "seed": 1}),
    ("strategies_rendezvous", {"strategy": "two-stage", "compression": "lossless",
                               "descriptor": "student64", "seed": 2}),
])
def test_extreme_cells_run(name, want, tmp_path, monkeypatch):
    from mrsim.cli import main

    spec, plan = _plan(name)
    run = _cell(plan, **want)
    monkeypatch.chdir(ROOT)  # the rendezvous link names its file relative to the repository
    args = ["run", str(spec.base), "--out", str(tmp_path / "run"), "--quiet", "--workers", "1"]
    for k, v in {**dict(spec.fixed), **run.point.overrides(), "duration_s": 8}.items():
        args += ["--set", f"{k}={v}"]
    assert main(args) == 0
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["exchange"]["strategy"] == want["strategy"]
    assert s["exchange"]["compression"] == want["compression"]
    assert s["descriptor"] == want["descriptor"] and s["decode_errors"] == 0
