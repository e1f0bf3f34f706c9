"""Issue 13 end to end on scenarios/tiny.yaml, shortened to 6 s: strategies, compression,
accounting per message kind, rendezvous windows, one-line errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "scenarios" / "tiny.yaml"


def _run(out: Path, *sets: str) -> dict:
    from mrsim.cli import main

    args = ["run", str(TINY), "--out", str(out), "--quiet", "--workers", "1",
            "--set", "duration_s=6"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    return json.loads((out / "summary.json").read_text()) | {"_out": out}


def _messages(run: dict) -> list[dict]:
    with open(run["_out"] / "messages.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("exchange")
    windows = tmp / "windows.csv"
    windows.write_text("robot,t_start_s,t_end_s\nr1,0,1\nr1,4,5\nr2,2,3\n")
    slow = "link=64kbps,20ms"
    return {
        "full": _run(tmp / "full", slow),
        "two-stage": _run(tmp / "two", slow, "exchange.strategy=two-stage"),
        "adaptive": _run(tmp / "adaptive", slow, "exchange.strategy=adaptive"),
        "none-unlimited": _run(tmp / "none_u"),
        "lossless-unlimited": _run(tmp / "lossless_u", "compression=lossless"),
        "quantised-unlimited": _run(tmp / "quantised_u", "compression=quantised"),
        "rendezvous": _run(tmp / "rdv", f"link=unlimited,rendezvous={windows}",
                           "send.policy=drop-oldest", "send.max_backlog=100"),
        "budget": _run(tmp / "budget", "server.verify_budget=1", "server.verify_budget_period_s=4"),
        "_windows": {"r1": [(0, 1), (4, 5)], "r2": [(2, 3)]},
    }


def test_bytes_per_kind_in_summary_match_messages_csv(runs):
    for name in ("full", "two-stage", "adaptive"):
        rows = _messages(runs[name])
        for robot in runs[name]["robots"]:
            for kind, size in robot["bytes_by_kind"].items():
                expect = sum(int(m["size_bytes"]) for m in rows if m["robot"] == robot["name"]
                             and m["kind"] == kind and m["t_sent_s"] != "")
                assert size == expect, (name, robot["name"], kind)
            up = sum(robot["bytes_by_kind"][k] for k in ("keyframe", "global", "odometry"))
            assert robot["uplink_bytes"] == up


def test_full_sends_keyframes_two_stage_sends_globals_and_answers(runs):
    full, two = runs["full"], runs["two-stage"]
    kinds_full = {m["kind"] for m in _messages(full)}
    assert kinds_full <= {"keyframe", "correction"}
    kinds_two = {m["kind"] for m in _messages(two)}
    assert {"global", "request", "keyframe"} <= kinds_two
    for r_full, r_two in zip(full["robots"], two["robots"]):
        assert r_two["keyframes"] == r_full["keyframes"]
        # every keyframe's global goes out (466 B each); far more of them reach the server than
        # full keyframes do over the same link
        assert r_two["messages_by_kind"]["global"]["made"] == r_two["keyframes"]
        assert r_two["bytes_by_kind"]["global"] == 466 * r_two["messages_by_kind"]["global"]["sent"]
        assert r_two["keyframes_delivered"] > 2 * r_full["keyframes_delivered"]
    ex = two["exchange"]
    assert ex["requests_sent"] > 0 and ex["answers_received"] > 0
    # a full keyframe the server holds is matched against its held candidates, each pair once
    with open(two["_out"] / "loops.csv") as f:
        pairs = [(r["robot_a"], r["kf_a"], r["robot_b"], r["kf_b"]) for r in csv.DictReader(f)]
    assert pairs and len(pairs) == len(set(pairs))
    assert "free_verification_candidates" in ex  # reported (0 in 6 s: tests/mrsim/server)
    assert sum(r["exchange"]["answers_sent"] for r in two["robots"]) >= ex["answers_received"]


def test_adaptive_sends_smaller_keyframes_and_keeps_latency_down(runs):
    full, ad = runs["full"], runs["adaptive"]
    for r_full, r_ad in zip(full["robots"], ad["robots"]):
        assert r_ad["keyframe_bytes_mean"] < r_full["keyframe_bytes_mean"]
        assert r_ad["mean_delivery_latency_s"] < r_full["mean_delivery_latency_s"]
        assert 0.25 <= r_ad["exchange"]["mean_feature_fraction"] < 1.0
        assert r_ad["exchange"]["throughput_estimate_bps"] < 64_000
    assert ad["exchange"]["late_keyframes"] == 0  # skipped keyframes' poses arrive in order


def test_lossless_is_smaller_and_changes_nothing_else(runs):
    none, lossless, quant = (runs[k] for k in ("none-unlimited", "lossless-unlimited",
                                               "quantised-unlimited"))
    for a, b, q in zip(none["robots"], lossless["robots"], quant["robots"]):
        assert q["keyframe_bytes_mean"] < b["keyframe_bytes_mean"] < a["keyframe_bytes_mean"]
        assert q["bits_per_feature"] < b["bits_per_feature"] < a["bits_per_feature"]
    # an unlimited link delivers at the same instants: the same arrays give the same loops
    loops = [(r["_out"] / "loops.csv").read_text() for r in (none, lossless)]
    assert loops[0] == loops[1]
    assert lossless["ate_rmse_m_joint"] == none["ate_rmse_m_joint"]


def test_rendezvous_delivers_only_inside_contact_windows(runs):
    rdv, windows = runs["rendezvous"], runs["_windows"]
    rows = [m for m in _messages(rdv) if m["kind"] == "keyframe" and m["t_delivered_s"]]
    assert rows
    for m in rows:
        t = float(m["t_delivered_s"])
        assert any(a <= t <= b + 1e-6 for a, b in windows[m["robot"]]), m
    r1 = next(r for r in rdv["robots"] if r["name"] == "r1")
    # made while out of contact, stored (drop-oldest, backlog 100) and sent at 4 s
    assert any(float(m["t_delivered_s"]) >= 4 for m in rows if m["robot"] == "r1")
    assert r1["keyframes_delivered"] > r1["keyframes"] / 2
    assert rdv["link"]["spec"].endswith("windows.csv")


@pytest.mark.parametrize("args,match", [
    (["--set", "exchange.strategy=two-stages"], "exchange.strategy: 'two-stages' is not allowed "
                                                "(did you mean 'two-stage'?)"),
    (["--set", "compression=zstd"], "exchange.compression: 'zstd' is not allowed"),
    (["--link", "128kbps,contact=5s..2s"], "reversed"),
])
def test_bad_exchange_input_is_one_line_exit_1(args, match, tmp_path):
    p = subprocess.run([sys.executable, "-m", "mrsim", "run", str(TINY), "--out", str(tmp_path),
                        *args], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], p.stderr


def test_bad_rendezvous_file_is_one_line_naming_file_and_row(tmp_path):
    bad = tmp_path / "w.csv"
    bad.write_text("robot,t_start_s,t_end_s\nr1,0,5\nr2,3,4\nr2,3.5,6\n")
    p = subprocess.run([sys.executable, "-m", "mrsim", "run", str(TINY), "--out", str(tmp_path),
                        "--link", f"1Mbps,rendezvous={bad}"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "row 4" in lines[0], p.stderr


def test_loop_closure_budget_caps_verifications_per_pair_and_period(runs):
    free, capped = runs["none-unlimited"], runs["budget"]
    with open(capped["_out"] / "loops.csv") as f:
        verified = list(csv.DictReader(f))
    pairs: dict = {}
    for lp in verified:
        key = tuple(sorted((lp["robot_a"], lp["robot_b"])))
        pairs.setdefault(key, []).append(float(lp["t_s"]))
    for times in pairs.values():  # at most one verification in any 4 s
        assert all(b - a >= 4.0 - 1e-9 for a, b in zip(times, times[1:])), times
    assert capped["exchange"]["verifications_refused_by_budget"] > 0
    assert len(verified) < free["loops_accepted"] + free["loops_rejected"]


def test_the_study_scripts_read_runs(runs, tmp_path, capsys):
    """benchmarks/loop_timeline.py and strategy_targets.py on the 6-s runs (figures from files)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import loop_timeline
        import strategy_targets
    finally:
        sys.path.pop(0)
    two = runs["two-stage"]
    t = loop_timeline.timeline(two["_out"])
    with open(two["_out"] / "loops.csv") as f:
        loops = list(csv.DictReader(f))
    assert t["strategy"] == "two-stage" and t["verified"] == len(loops)
    assert t["accepted"] == sum(r["accepted"] == "1" for r in loops)
    assert t["answers"] == sum(m["kind"] == "keyframe" and m["outcome"] == "delivered"
                               for m in _messages(two))
    (tmp_path / "runs").mkdir()
    for name in ("full", "two-stage"):
        (tmp_path / "runs" / name).symlink_to(runs[name]["_out"])
    assert strategy_targets.main([str(tmp_path), "--link", "64kbps,20ms",
                                  "--figure", str(tmp_path / "p.png")]) == 0
    out = capsys.readouterr().out
    assert "two-stage" in out and (tmp_path / "p.png").stat().st_size > 10_000
