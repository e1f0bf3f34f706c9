"""Typed run results (mrsim.results): summary.json unchanged, read back losslessly, consumers
read attributes.

The golden files are the summary.json of tiny.yaml (and of 8 s two-stage / adaptive variants)
written by mrsim before the typed results existed (commit a29e786), so they pin the file's
keys, their order and their values. A deliberate change of the simulation's numbers means
writing them again: ``MRSIM_WRITE_GOLDEN=1 python -m pytest tests/mrsim/test_results.py``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from mrsim.results import (
    ExchangeSummary,
    Loop,
    MessageCounts,
    RobotSummary,
    RunResult,
    RunSummary,
    Trajectories,
    field_name,
    read_summary,
)

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).parent / "golden"
TINY = ROOT / "scenarios" / "tiny.yaml"
GOLDENS = ("tiny", "tiny_two_stage", "tiny_adaptive")
RUN_DEPENDENT = {"wall_s"}  # the only key whose value depends on the machine


def golden(name: str) -> dict:
    return json.loads((GOLDEN / f"{name}_summary.json").read_text())


def assert_same_json(got, want, path="summary"):
    """Same keys in the same order, same types, numbers equal to 1e-9 (relative)."""
    if isinstance(want, dict):
        assert isinstance(got, dict), path
        assert list(got) == list(want), f"{path}: keys differ"
        for k in want:
            if f"{path}.{k}".split(".", 1)[1] not in RUN_DEPENDENT:
                assert_same_json(got[k], want[k], f"{path}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want)):
            assert_same_json(g, w, f"{path}[{i}]")
    elif isinstance(want, float):
        assert isinstance(got, float), f"{path}: {got!r} is not a float"
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12), path
    else:
        assert type(got) is type(want) and got == want, f"{path}: {got!r} != {want!r}"


# --- the records, without a run ----------------------------------------------------------


@pytest.mark.parametrize("name", GOLDENS)
def test_from_dict_to_dict_is_the_file_byte_for_byte(name):
    data = golden(name)
    summary = RunSummary.from_dict(data)
    assert json.dumps(summary.to_dict(), indent=2) == json.dumps(data, indent=2)
    assert not summary.extra and all(not r.extra for r in summary.robots)
    assert RunSummary.from_dict(summary.to_dict()) == summary


def test_nested_figures_are_typed():
    s = RunSummary.from_dict(golden("tiny_two_stage"))
    r = s.robots[0]
    assert isinstance(r, RobotSummary) and isinstance(s.exchange, ExchangeSummary)
    assert isinstance(r.messages_by_kind["global"], MessageCounts)
    assert r.messages_by_kind["global"].made == r.keyframes  # two-stage: a global per keyframe
    assert s.exchange.strategy == "two-stage" and s.exchange.extra["requests_sent"] > 0
    assert r.exchange["answers_sent"] == r.messages_by_kind["keyframe"].made
    assert isinstance(s.dataset_origins, tuple)
    assert s.robot("r2").name == "r2"
    with pytest.raises(KeyError, match="robots: r1, r2"):
        s.robot("r3")
    assert s.uplink_spec == "256kbps" and s.uplink_rate_bps == 256000.0
    assert RunSummary.from_dict(golden("tiny")).uplink_rate_bps is None  # unlimited


def test_a_strategy_without_figures_writes_no_robot_exchange_key():
    data = golden("tiny")
    assert "exchange" not in data["robots"][0]
    s = RunSummary.from_dict(data)
    assert s.robots[0].exchange is None
    assert "exchange" not in s.robots[0].to_dict()


def test_records_are_frozen():
    s = RunSummary.from_dict(golden("tiny"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.seed = 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.robots[0].keyframes = 3


def test_an_older_or_newer_summary_reads_back_without_losing_anything():
    old = {"scenario": "x", "robots": [{"name": "a", "keyframes": 3, "made_up": [1]}],
           "future_key": {"k": 1}}
    s = RunSummary.from_dict(old)
    assert s.scenario == "x" and s.ate_rmse_m_joint is None and s.exchange is None
    assert s.robots[0].keyframes == 3 and s.robots[0].uplink_kbps is None
    assert s.extra == {"future_key": {"k": 1}} and s.robots[0].extra == {"made_up": [1]}
    back = s.to_dict()
    assert back["future_key"] == {"k": 1} and back["robots"][0]["made_up"] == [1]


def test_with_extra_appends_after_the_standard_keys():
    s = RunSummary.from_dict(golden("tiny"))
    t = s.with_extra(architecture="decentralised", mesh={"range_m": 30.0})
    assert list(t.to_dict())[-2:] == ["architecture", "mesh"]
    assert list(t.to_dict())[:-2] == list(golden("tiny"))
    assert s.extra == {}  # the original is unchanged


def test_field_name_checks_the_records():
    assert field_name(RunSummary, "ate_rmse_m_joint") == "ate_rmse_m_joint"
    with pytest.raises(KeyError, match="no field 'ate_joint'"):
        field_name(RunSummary, "ate_joint")


def test_read_summary_errors_are_one_line(tmp_path):
    from mrsim.errors import DatasetError

    with pytest.raises(DatasetError, match="no such file"):
        read_summary(tmp_path)
    (tmp_path / "summary.json").write_text("{not json")
    with pytest.raises(DatasetError, match="not valid JSON") as err:
        read_summary(tmp_path)
    assert "\n" not in str(err.value)
    (tmp_path / "summary.json").write_text("[1, 2]")
    with pytest.raises(DatasetError, match="expected a JSON object, found list"):
        read_summary(tmp_path / "summary.json")


def test_the_printed_table_reads_the_typed_summary():
    from mrsim.outputs import summary_table

    text = summary_table(RunSummary.from_dict(golden("tiny")))
    lines = text.splitlines()
    assert lines[0].split()[:2] == ["robot", "sequence"]
    assert lines[2].split()[:3] == ["r1", "MH_01", "0.011"]
    assert "81/81" in lines[2] and "0/22" in lines[2]
    assert lines[-1].startswith("joint ATE: final 0.016 m, online 0.016 m, odometry 0.096 m")
    assert "loops accepted 22 (0 false), rejected 81 | synthetic data" in lines[-1]


def test_results_row_aggregates_robots_from_the_typed_summary():
    from mrsim.experiments.store import RunRecord, result_row

    data = golden("tiny")
    row = result_row(RunRecord("id", {}, "", data, {"network": {"uplink": "unlimited"}}))
    kbps = [r["uplink_kbps"] for r in data["robots"]]
    assert row["uplink_kbps"] == pytest.approx(sum(kbps) / 2)
    assert row["keyframes"] == sum(r["keyframes"] for r in data["robots"])
    assert row["delivered_ratio"] == 1.0 and row["n_robots"] == 2
    assert row["loops_rejected"] == data["loops_rejected"]  # the summary's own total
    assert row["r2.messages_by_kind.keyframe.made"] == 81
    assert row["exchange.strategy"] == "full" and math.isinf(row["link_rate_bps"])


# --- a real run of tiny.yaml against the golden file ----------------------------------------


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from mrsim import load_scenario, run_scenario

    out = tmp_path_factory.mktemp("golden") / "run"
    result = run_scenario(load_scenario(TINY), out, workers=1)
    if os.environ.get("MRSIM_WRITE_GOLDEN"):
        (GOLDEN / "tiny_summary.json").write_text((out / "summary.json").read_text())
    return result


def test_tiny_summary_json_is_unchanged(tiny_run):
    written = json.loads((tiny_run.out_dir / "summary.json").read_text())
    assert_same_json(written, golden("tiny"))
    assert written == tiny_run.summary.to_dict() == tiny_run.to_dict()


def test_the_run_result_is_typed(tiny_run):
    assert isinstance(tiny_run, RunResult) and isinstance(tiny_run.summary, RunSummary)
    with pytest.raises(dataclasses.FrozenInstanceError):
        tiny_run.out_dir = None
    assert set(tiny_run.trajectories) == {"r1", "r2"}
    tr = tiny_run.trajectories["r1"]
    assert isinstance(tr, Trajectories)
    n = len(tr.t_s)
    for kind in ("gt", "odom", "online", "final"):
        assert tr.kind(kind).shape == (n, 4, 4)
    np.testing.assert_allclose(tr.final[:, 3], np.tile([0, 0, 0, 1], (n, 1)))
    assert all(isinstance(lp, Loop) for lp in tiny_run.loops)
    assert sum(lp.accepted for lp in tiny_run.loops) == tiny_run.summary.loops_accepted
    rows = (tiny_run.out_dir / "loops.csv").read_text().splitlines()[1:]
    assert len(rows) == len(tiny_run.loops)
    first = rows[0].split(",")
    lp = tiny_run.loops[0]
    assert (first[1], int(first[2]), first[5], int(first[7])) == (
        lp.robot_a, lp.kf_a, lp.kind, int(lp.accepted))
