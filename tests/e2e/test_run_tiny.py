"""End to end on scenarios/tiny.yaml (two robots, 20 s of synthetic MH_01/MH_02)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "scenarios" / "tiny.yaml"


def _run(tmp: Path, *extra: str) -> dict:
    from mrsim.cli import main

    out = tmp / ("run" + "_".join(e.strip("-").replace("/", "") for e in extra))
    assert main(["run", str(TINY), "--out", str(out), "--quiet", "--workers", "1", *extra]) == 0
    return json.loads((out / "summary.json").read_text()) | {"_out": str(out)}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tiny")
    return {
        "unlimited": _run(tmp, "--link", "unlimited"),
        "unlimited_again": _run(tmp, "--link", "unlimited", "--set", "name=tiny"),
        "10Gbps": _run(tmp, "--link", "10Gbps"),
        "32kbps": _run(tmp, "--link", "32kbps"),
    }


def test_outputs_follow_the_contract(runs):
    s = runs["unlimited"]
    for key in ("scenario", "descriptor", "link", "seed", "dataset_source", "sim_duration_s",
                "wall_s", "ate_rmse_m_joint", "ate_rmse_m_joint_odom", "robots"):
        assert key in s
    assert s["dataset_source"] == "synthetic"
    for r in s["robots"]:
        for key in ("name", "sequence", "ate_rmse_m", "ate_rmse_m_online", "ate_rmse_m_odom",
                    "keyframes", "keyframes_delivered", "uplink_bytes", "uplink_kbps",
                    "loops_intra", "loops_inter", "loops_rejected", "mean_delivery_latency_s"):
            assert key in r
    out = Path(s["_out"])
    for r in s["robots"]:
        for kind in ("gt", "odom", "online", "final"):
            assert (out / "trajectories" / f"{r['name']}_{kind}.tum").stat().st_size > 0
    rows = list(csv.DictReader((out / "messages.csv").open()))
    assert {"robot", "kind", "id", "size_bytes", "t_sent_s", "t_delivered_s"} <= set(rows[0])
    kf = [r for r in rows if r["kind"] == "keyframe"]
    assert len(kf) == sum(r["keyframes"] for r in s["robots"])
    assert (out / "loops.csv").exists()


def test_loop_closure_beats_odometry(runs):
    s = runs["unlimited"]
    assert s["loops_accepted"] >= 1
    assert s["ate_rmse_m_joint"] < 0.8 * s["ate_rmse_m_joint_odom"]


def test_slow_link_delivers_fewer_keyframes_and_hurts_online_accuracy(runs):
    fast, slow = runs["unlimited"], runs["32kbps"]
    n_fast = sum(r["keyframes_delivered"] for r in fast["robots"])
    n_slow = sum(r["keyframes_delivered"] for r in slow["robots"])
    assert n_slow < 0.3 * n_fast
    assert slow["ate_rmse_m_joint_online"] > fast["ate_rmse_m_joint_online"]
    for r in slow["robots"]:
        assert r["uplink_kbps"] <= 32 * 1.05


def test_a_lossy_link_never_reports_more_than_its_rate(tmp_path):
    """Lost messages took their wire time too: the rate's window runs until the link is done
    with the last message sent, delivered or lost (it ended at the last delivery, and a
    256 kbit/s link with 20 % loss reported 266-267 kbit/s)."""
    s = _run(tmp_path, "--link", "256kbps,20%-loss", "--set", "duration_s=10")
    for r in s["robots"]:
        assert r["keyframes_lost"] > 0
        assert 0.9 * 256 < r["uplink_kbps"] <= 256 * (1 + 1e-9)


def test_periodic_optimisation_takes_every_loop_at_most_once_a_period(runs, tmp_path):
    """server.optimise_period_s: at most one optimisation per period, loops still closed and
    corrected; left at 0 (the default) it is out of the run id."""
    s = _run(tmp_path, "--link", "unlimited", "--set", "server.optimise_period_s=4")
    base = runs["unlimited"]
    assert s["config_hash"] != base["config_hash"]
    assert s["loops_accepted"] >= 1
    assert 1 <= s["optimisations"] <= s["sim_duration_s"] / 4 + 1 < base["optimisations"]
    assert all(r["corrections_received"] >= 1 for r in s["robots"])
    again = _run(tmp_path, "--link", "unlimited", "--set", "server.optimise_period_s=0")
    assert again["config_hash"] == base["config_hash"]


@pytest.mark.parametrize("method", ["usac-fast", "ransac"])
def test_other_estimators_close_loops_under_their_own_run_id(runs, tmp_path, method):
    """server.pnp_method: another estimator than the default (poselib), so another run id, and
    it still closes and corrects loops; naming the default keeps the default's run id."""
    s = _run(tmp_path, "--link", "unlimited", "--set", f"server.pnp_method={method}")
    base = runs["unlimited"]
    assert s["config_hash"] != base["config_hash"]
    assert s["loops_accepted"] >= 1
    assert all(r["corrections_received"] >= 1 for r in s["robots"])
    again = _run(tmp_path, "--link", "unlimited", "--set", "server.pnp_method=poselib")
    assert again["config_hash"] == base["config_hash"]


def _median_lag_s(summary: dict) -> float:
    """How far behind the server ran: verification time minus the query keyframe's capture."""
    out = Path(summary["_out"])
    t_kf = {(k["robot"], k["kf_id"]): float(k["t_s"])
            for k in csv.DictReader((out / "keyframes.csv").open())}
    lags = sorted(float(lp["t_s"]) - t_kf[(lp["robot_b"], lp["kf_b"])]
                  for lp in csv.DictReader((out / "loops.csv").open()))
    return lags[len(lags) // 2]


def test_server_workers_keep_up_where_one_cannot(runs, tmp_path):
    """server.workers: a server too slow for the team on one core (0.4 s per keyframe) keeps up
    better on four, and verifies more; 1 (the default) is out of the run id."""
    slow = ("--link", "unlimited", "--set", "server.process_keyframe_s=0.4")
    one = _run(tmp_path, *slow)
    four = _run(tmp_path, *slow, "--set", "server.workers=4")
    assert one["config_hash"] != four["config_hash"]
    assert _median_lag_s(four) < 0.5 * _median_lag_s(one)
    assert four["loops_accepted"] >= 1 and four["loops_rejected"] + four["loops_accepted"] > (
        one["loops_rejected"] + one["loops_accepted"])
    again = _run(tmp_path, "--link", "unlimited", "--set", "server.workers=1")
    assert again["config_hash"] == runs["unlimited"]["config_hash"]


def test_unlimited_and_10gbps_agree(runs):
    """Every keyframe arrives either way. The microseconds a 10 Gbit/s link adds change the order
    in which the server meets near-simultaneous keyframes, and with it which of several marginal
    loop candidates (the calibrated world has many) it verifies first: the errors agree to a few
    millimetres, not exactly (measured: 16.4 vs 17.5 mm joint)."""
    a, b = runs["unlimited"], runs["10Gbps"]
    assert b["ate_rmse_m_joint"] == pytest.approx(a["ate_rmse_m_joint"], abs=3e-3)
    for ra, rb in zip(a["robots"], b["robots"]):
        assert ra["keyframes_delivered"] == rb["keyframes_delivered"]
        assert rb["ate_rmse_m"] == pytest.approx(ra["ate_rmse_m"], abs=3e-3)


def test_same_seed_same_summary(runs):
    a, b = dict(runs["unlimited"]), dict(runs["unlimited_again"])
    for s in (a, b):
        s.pop("wall_s"), s.pop("_out")
    assert a == b


def test_ate_agrees_with_evo(runs):
    from evo.core import metrics, sync
    from evo.tools import file_interface

    s = runs["unlimited"]
    out = Path(s["_out"])
    r = s["robots"][0]
    gt = file_interface.read_tum_trajectory_file(str(out / "trajectories" / f"{r['name']}_gt.tum"))
    est = file_interface.read_tum_trajectory_file(str(out / "trajectories" / f"{r['name']}_final.tum"))
    gt, est = sync.associate_trajectories(gt, est)
    est.align(gt)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((gt, est))
    assert ape.get_statistic(metrics.StatisticsType.rmse) == pytest.approx(r["ate_rmse_m"], rel=1e-3)


@pytest.mark.parametrize("args,match", [
    (["--link", "128kpbs"], "kpbs"),
    (["--descriptor", "nope"], "descriptor: "),
    (["--keyframe-rate", "0"], "keyframes.rate_hz"),
    (["--keyframe-rate", "50"], "above the camera rate"),
    (["--set", "robots.0.source=/nonexistent/MH_01"], "/nonexistent/MH_01"),
    (["--set", "keyframes.rat=3"], "did you mean"),
])
def test_user_errors_are_one_line_exit_1(args, match, tmp_path):
    p = subprocess.run([sys.executable, "-m", "mrsim", "run", str(TINY), "--out", str(tmp_path), *args],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], p.stderr
    assert "Traceback" not in p.stderr


def test_invalid_yaml_is_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    p = subprocess.run([sys.executable, "-m", "mrsim", "run", str(bad)], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 1 and "bad.yaml" in p.stderr and len(p.stderr.strip().splitlines()) == 1
