"""Sweeps with the real simulator on scenarios/tiny.yaml (shortened), end to end."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pandas as pd
import pytest

from mrsim.experiments.executor import run_sweep
from mrsim.experiments.sweep import load_sweep, plan_sweep

ROOT = Path(__file__).resolve().parents[3]


def _sweep(tmp_path: Path, body: str, workers: int = 2):
    path = tmp_path / "sweep.yaml"
    path.write_text(body.format(tiny=ROOT / "scenarios" / "tiny.yaml"))
    plan = plan_sweep(load_sweep(path))
    report = run_sweep(plan, tmp_path / "out", workers=workers, progress=io.StringIO())
    return plan, report, pd.read_csv(tmp_path / "out" / "results.csv")


def test_a_real_sweep_records_what_the_links_did(tmp_path):
    plan, report, df = _sweep(tmp_path, """\
base: {tiny}
set: {{duration_s: 2}}
axes:
  link: [32kbps, unlimited]
""")
    assert report.ok, report.failed
    assert len(df) == 2 and list(df["run"]) == [r.run_id for r in plan.runs]
    slow, fast = df.set_index("link").loc["32kbps"], df.set_index("link").loc["unlimited"]
    assert slow["delivered_ratio"] < fast["delivered_ratio"] == 1.0
    assert slow["uplink_kbps"] < fast["uplink_kbps"]
    assert slow["link_rate_bps"] == 32000 and fast["link_rate_bps"] == float("inf")
    for col in ("ate_rmse_m_joint", "ate_rmse_m_joint_online", "ate_rmse_m_joint_odom",
                "r1.ate_rmse_m", "r2.uplink_kbps", "wall_s"):
        assert df[col].notna().all(), col
    summary = json.loads((tmp_path / "out" / "runs" / plan.runs[0].run_id / "summary.json")
                         .read_text())
    assert summary["config_hash"] == plan.runs[0].run_id  # the runner hashes as the sweep does


@pytest.mark.slow
def test_the_tiny_grid_runs_plots_and_reports(tmp_path):
    """experiments/tiny_grid.yaml end to end: 12 runs, the figures, one run's report."""
    from mrsim.experiments.plots import write_figures
    from mrsim.experiments.report import write_report

    plan = plan_sweep(load_sweep(ROOT / "experiments" / "tiny_grid.yaml"))
    report = run_sweep(plan, tmp_path / "out", progress=io.StringIO())
    assert report.ok and report.finished == 12
    written = {p.name for p in write_figures(tmp_path / "out", formats=("png",))}
    assert {"ate_vs_bandwidth.png", "pareto.png", "delivered_vs_bandwidth.png"} <= written
    page = write_report(tmp_path / "out" / "runs" / plan.runs[0].run_id, max_frames=20)
    assert "image/gif" in page.read_text()


@pytest.mark.parametrize("path", sorted((ROOT / "experiments").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_sweep_definition_plans(path):
    plan = plan_sweep(load_sweep(path))
    assert len(plan.runs) > 0
    assert len({r.run_id for r in plan.runs}) == len(plan.runs) and plan.duplicates == 0


@pytest.mark.parametrize("study", ["architecture", "bandwidth", "paper", "strategies", "strategies_rendezvous"])
def test_committed_study_results_are_still_addressed_by_their_sweep(study):
    """Run ids are config hashes: a schema change that moved them would orphan every stored
    run (and make the committed results.csv describe runs the sweep no longer names)."""
    import pandas as pd

    plan = plan_sweep(load_sweep(ROOT / "experiments" / f"{study}.yaml"))
    committed = pd.read_csv(ROOT / "experiments" / "results" / study / "results.csv")
    assert [r.run_id for r in plan.runs] == list(committed["run"])


def test_a_field_added_later_is_left_out_of_the_hash_at_its_default():
    import dataclasses

    from mrsim.config.scenario import load_scenario
    from mrsim.config.schema import to_dict

    sc = load_scenario(ROOT / "scenarios" / "tiny.yaml")
    assert "min_distance_px" in sc.to_dict()["features"]  # shown in the resolved config
    assert "min_distance_px" not in to_dict(sc, for_hash=True)["features"]
    denser = dataclasses.replace(sc, features=dataclasses.replace(sc.features, min_distance_px=3.0))
    assert denser.config_hash() != sc.config_hash()
    assert to_dict(denser, for_hash=True)["features"]["min_distance_px"] == 3.0


def test_the_estimator_table_pairs_runs_on_descriptor_link_and_seed():
    """experiments/pnp_table.py on the committed bandwidth study against itself, one side with a
    loop more per run: every 7 Hz run pairs, and the paired difference is exactly that loop."""
    import sys

    sys.path.insert(0, str(ROOT / "experiments"))
    try:
        import pnp_table
    finally:
        sys.path.pop(0)
    ransac = pd.read_csv(ROOT / "experiments" / "results" / "bandwidth" / "results.csv")
    poselib = ransac.assign(loops_accepted=ransac["loops_accepted"] + 1)
    pairs = pnp_table.paired(poselib, ransac, rate=7)
    assert len(pairs) == (ransac["keyframe_rate"] == 7).sum() > 0
    assert ((pairs["loops_poselib"] - pairs["loops_ransac"]) == 1).all()
    assert (pairs["final_cm_poselib"] == pairs["final_cm_ransac"]).all()
    table = pnp_table.table(pairs)
    assert table.count("\n") == 1 + pairs.groupby(["descriptor", "link"]).ngroups
