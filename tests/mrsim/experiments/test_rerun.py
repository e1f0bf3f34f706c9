"""Rerun recordings out: ``mrsim run --rerun`` / ``mrsim report --rerun`` write an .rrd that
rerun's own reader opens again with the run's entities on the simulation clock; bad paths and
a missing rerun-sdk are one line."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from mrsim.cli import main
from mrsim.experiments.report.rerun import in_flight, write_rerun
from tests.conftest import ROOT

pytest.importorskip("rerun", reason="rerun-sdk is in the test extra: pip install -e '.[test]'")


def read_rrd(path) -> dict[str, dict]:
    """entity -> rows, components and sim_time range (s; None when static), read back with
    rerun's RrdReader."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    out: dict[str, dict] = {}
    reader = RrdReader(path)
    assert [s.application_id for s in reader.recordings()] == ["mrsim"]
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        e = out.setdefault(chunk.entity_path, {"rows": 0, "static_rows": 0, "components": set(),
                                               "t": []})
        e["components"] |= {n for n in batch.schema.names if ":" in n}
        if chunk.is_static:
            e["static_rows"] += chunk.num_rows
            continue
        assert chunk.timeline_names == ["sim_time"], chunk.entity_path  # no wall-clock timeline
        e["rows"] += chunk.num_rows
        e["t"] += batch.column("sim_time").cast(pa.int64()).to_pylist()
    for e in out.values():
        e["t_s"] = (min(e["t"]) * 1e-9, max(e["t"]) * 1e-9) if e["t"] else None
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A 3 s two-robot run, recorded with --rerun into a folder that does not exist yet."""
    root = tmp_path_factory.mktemp("rerun")
    out, rrd = root / "run", root / "new" / "folder" / "run.rrd"
    rc = main(["run", str(ROOT / "scenarios" / "tiny.yaml"), "--set", "duration_s=3", "--out",
               str(out), "--quiet", "--workers", "1", "--rerun", str(rrd), "--rerun-images", "3"])
    assert rc == 0
    return out, rrd


def test_run_rerun_records_the_run_on_its_simulation_clock(run_dir):
    out, rrd = run_dir
    ent = read_rrd(rrd)
    kf = pd.read_csv(out / "keyframes.csv")
    for robot in ("r1", "r2"):
        for kind in ("gt", "odom", "online", "final"):
            e = ent[f"/world/robots/{robot}/{kind}"]
            tum = np.loadtxt(out / "trajectories" / f"{robot}_{kind}.tum")
            assert e["rows"] == len(tum) and "Points3D:positions" in e["components"]
            assert e["t_s"] == pytest.approx((0.0, tum[-1, 0] - tum[0, 0]), abs=1e-6)
        mine = kf[kf["robot"] == robot]
        e = ent[f"/world/robots/{robot}/keyframes"]
        assert e["rows"] == len(mine) >= 10
        assert e["t_s"] == pytest.approx((mine["t_s"].min(), mine["t_s"].max()), abs=1e-6)
        images = ent[f"/images/{robot}/cam0"]
        assert images["rows"] == len(mine[::3]) and "EncodedImage:blob" in images["components"]
        assert ent[f"/images/{robot}/cam0/features"]["rows"] == len(mine[::3])
        for direction in ("up", "down"):
            for series in ("backlog_bytes", "offered_kbps", "delivered_kbps"):
                assert f"/links/{robot}/{direction}/{series}" in ent
    msgs = pd.read_csv(out / "messages.csv")
    flying = ent["/network/in_flight/keyframe"]
    sent = msgs[msgs["kind"] == "keyframe"]
    assert flying["t_s"][0] == pytest.approx(sent["t_sent_s"].min(), abs=1e-6)
    assert flying["t_s"][1] == pytest.approx(sent["t_delivered_s"].max(), abs=1e-6)
    assert ent["/summary"]["static_rows"] == 1
    shutil.rmtree(rrd.parent.parent)


def test_report_rerun_writes_the_recording_of_a_run_folder(run_dir, tmp_path):
    """The same code path from the folder alone; loops by outcome, lost messages counted."""
    out, _ = run_dir
    folder = tmp_path / "run"
    shutil.copytree(out, folder)
    kf = pd.read_csv(folder / "keyframes.csv")
    k1 = kf[kf["robot"] == "r1"]["kf_id"].tolist()
    k2 = kf[kf["robot"] == "r2"]["kf_id"].tolist()
    loops = pd.DataFrame([
        (1.0, "r2", k2[1], "r1", k1[1], "inter", 50, 1, "", 1, 0.5),  # accepted
        (1.5, "r2", k2[2], "r1", k1[2], "inter", 12, 0, "inliers", 1, 0.4),  # rejected
        (2.0, "r1", k1[0], "r1", k1[5], "intra", 40, 1, "", 0, 0.6),  # false
        (2.5, "r2", k2[3], "r1", k1[4], "inter", 60, 1, "", 1, 0.7),  # accepted
    ], columns=["t_s", "robot_a", "kf_a", "robot_b", "kf_b", "kind", "inliers", "accepted",
                "reason", "true_loop", "score"])
    loops.to_csv(folder / "loops.csv", index=False)
    msgs = pd.read_csv(folder / "messages.csv")
    lost = msgs.index[msgs["kind"] == "keyframe"][[2, 5]]
    msgs.loc[lost, "t_delivered_s"] = np.nan
    msgs.loc[lost, "outcome"] = "lost"
    msgs.to_csv(folder / "messages.csv", index=False)
    rrd = tmp_path / "report.rrd"
    assert main(["report", str(folder), "--no-animation", "--rerun", str(rrd)]) == 0
    ent = read_rrd(rrd)
    for name, times in (("accepted", (1.0, 2.5)), ("rejected", (1.5, 1.5)), ("false", (2.0, 2.0))):
        e = ent[f"/world/loops/{name}"]
        assert e["rows"] == (2 if name == "accepted" else 1) and e["t_s"] == pytest.approx(times)
        assert ent[f"/stats/loops/{name}"]["rows"] == e["rows"]
    assert ent["/log/loops"]["rows"] == 4
    lost_t = sorted(msgs.loc[lost, "t_sent_s"])
    assert ent["/network/lost/keyframe"]["rows"] == 2
    assert ent["/network/lost/keyframe"]["t_s"] == pytest.approx((lost_t[0], lost_t[1]))
    assert "/images/r1/cam0" not in ent  # images only when asked for
    again = tmp_path / "again.rrd"
    write_rerun(folder, again)
    assert read_rrd(again).keys() == ent.keys()


def test_in_flight_counts_messages_between_send_and_delivery():
    t, n = in_flight(np.array([0.0, 1.0, 1.0, 3.0]), np.array([2.0, 1.0, 4.0, 3.0]))
    # at 1.0 one is delivered the instant it is sent (never counted), one more starts
    assert t.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0] and n.tolist() == [1, 2, 1, 1, 0]
    t, n = in_flight(np.array([]), np.array([]))
    assert len(t) == len(n) == 0


def _one_line_error(capsys, argv) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "Traceback" not in err
    return err


def test_bad_rerun_paths_are_one_line_before_any_work(run_dir, tmp_path, capsys):
    out, _ = run_dir
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    err = _one_line_error(capsys, ["report", str(out), "--no-animation", "--rerun",
                                   str(blocker / "sub" / "run.rrd")])
    assert "cannot create its folder" in err and str(blocker / "sub") in err
    err = _one_line_error(capsys, ["report", str(out), "--rerun", str(tmp_path)])
    assert "is a folder" in err
    err = _one_line_error(capsys, ["report", str(out), "--rerun", str(tmp_path / "x.txt")])
    assert "ends in .rrd" in err
    err = _one_line_error(capsys, ["report", str(out), "--rerun-images", "2"])
    assert "--rerun-images needs --rerun" in err
    # run refuses before simulating: no run folder appears
    err = _one_line_error(capsys, ["run", str(ROOT / "scenarios" / "tiny.yaml"), "--out",
                                   str(tmp_path / "never"), "--rerun", str(blocker / "r.rrd")])
    assert not (tmp_path / "never").exists()


def test_without_rerun_sdk_the_flag_says_how_to_install_it(run_dir, tmp_path, capsys,
                                                           monkeypatch):
    import sys

    out, _ = run_dir
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    err = _one_line_error(capsys, ["report", str(out), "--rerun", str(tmp_path / "r.rrd")])
    assert "needs the rerun-sdk package" in err and "pip install 'mrsim[rerun]'" in err
