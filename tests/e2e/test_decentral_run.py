"""End to end: a decentralised tiny team (8 s), and the centralised default untouched."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "scenarios" / "tiny.yaml"
MESH = ROOT / "scenarios" / "tiny_mesh.yaml"
SHORT = ("--set", "duration_s=8", "--quiet", "--workers", "1")


def _run(scenario: Path, out: Path, *extra: str) -> dict:
    from mrsim.cli import main

    assert main(["run", str(scenario), "--out", str(out), *SHORT, *extra]) == 0
    return json.loads((out / "summary.json").read_text())


def _same(a: Path, b: Path, files=("messages.csv", "loops.csv", "keyframes.csv")) -> None:
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    sa.pop("wall_s"), sb.pop("wall_s")
    assert sa == sb
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


@pytest.fixture(scope="module")
def mesh_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("mesh") / "run"
    return out, _run(MESH, out)


def test_centralised_ignores_the_mesh_section(tmp_path):
    a = tmp_path / "default"
    b = tmp_path / "explicit"
    _run(TINY, a)
    _run(TINY, b, "--set", "architecture=centralised", "--set", "mesh.range_m=0.5",
         "--set", "mesh.gossip_s=3")
    _same(a, b, ("messages.csv", "loops.csv", "keyframes.csv", "link_timeline.csv"))
    assert "decentral" not in json.loads((a / "summary.json").read_text())


def test_decentralised_team_closes_loops_and_shares_them(mesh_run):
    out, s = mesh_run
    assert s["architecture"] == "decentralised"
    d = s["decentral"]
    assert d["loops_shared"] >= 1 and d["loops_known_by_all"] == d["loops_shared"]
    assert d["loop_latency_all_s"]["max"] > 0
    assert s["loops_accepted"] >= 1
    for r in s["robots"]:
        rd = r["decentral"]
        assert rd["bytes_sent"] >= rd["bytes_originated"] > 0
        assert rd["robots_in_map_final"] == 2  # the two robots merged into one map
        assert rd["team_ate_m_final"] is not None and rd["team_ate_m_final"] < 0.5
        assert r["exchange"]["results_applied"] >= 1
    # the lowest id optimises (both robots meet from the start): r1 sends, r2 applies
    opt = {r["name"]: r["exchange"]["optimisations"] for r in s["robots"]}
    assert opt["r1"] >= 1 and opt["r2"] == 0
    rows = list(csv.DictReader((out / "beliefs.csv").open()))
    assert {r["robot"] for r in rows} == {"r1", "r2"}
    assert rows[-1]["robots_in_map"] == "2"
    kinds = {r["kind"] for r in csv.DictReader((out / "messages.csv").open())}
    assert {"global", "hello", "request", "keyframe", "loop", "correction"} <= kinds
    for f in ("loop_knowledge.csv", "mesh_contacts.csv", "components.csv", "relayed.csv"):
        assert (out / f).exists(), f
    from mrsim.decentral.figures import write_mesh_figure

    png = write_mesh_figure(out)
    assert png == out / "mesh.png" and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_ten_robots_fit_in_memory(tmp_path):
    """mh12345x2_mesh (ten robots, multi-hop) for 30 s: the run's peak memory stays far below
    the machine's 24 GB (a full run was measured separately, see the README)."""
    import resource

    ten = ROOT / "scenarios" / "mh12345x2_mesh.yaml"
    from mrsim.cli import main

    out = tmp_path / "ten"
    assert main(["run", str(ten), "--out", str(out), "--quiet", "--workers", "1",
                 "--set", "duration_s=30"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert len(s["robots"]) == 10
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss < 6 * 1024 * 1024  # kB: 6 GB


def test_decentralised_run_is_deterministic(mesh_run, tmp_path):
    out, _ = mesh_run
    again = tmp_path / "again"
    _run(MESH, again)
    _same(out, again, ("messages.csv", "loops.csv", "beliefs.csv", "loop_knowledge.csv"))


def test_robots_that_never_meet(tmp_path, capsys):
    from mrsim.cli import main

    far = ("--set", "mesh.range_m=0.0001")
    rc = main(["run", str(MESH), "--out", str(tmp_path / "err"), *SHORT, *far])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1
    assert "r1, r2 never come within mesh.range_m 0.0001 m of another robot" in err[0]
    assert "mesh.on_isolated: alone" in err[0]
    s = _run(MESH, tmp_path / "alone", *far, "--set", "mesh.on_isolated=alone")
    assert s["decentral"]["warnings"] and s["loops_accepted"] >= 0
    assert all(r["loops_inter"] == 0 for r in s["robots"])
    assert all(r["decentral"]["robots_in_map_final"] == 1 for r in s["robots"])
    assert all(r["decentral"]["bytes_sent"] == 0 for r in s["robots"])


def test_beacons_cost_no_processing_time(tmp_path):
    """Hellos (here 100 per second from the peer) cost no modelled processing time: only the
    keyframes a robot admits do (``server.process_keyframe_s``), so its inbox drains. Before,
    every message cost 20 ms and the beacons alone kept the inbox growing to the end."""
    s = _run(MESH, tmp_path / "chatty", "--set", "mesh.gossip_s=0.01")
    assert all(r["exchange"]["hellos_sent"] > 500 for r in s["robots"])
    assert all(r["exchange"]["inbox_waiting_end"] <= 5 for r in s["robots"])
    assert s["loops_accepted"] >= 1  # before: 0, every keyframe stuck behind the beacons
