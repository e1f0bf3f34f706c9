"""Sweep execution with a fake runner: resume, failures, crashes, SIGKILL, the CLI and Dask."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from mrsim.errors import MrsimError
from mrsim.experiments.executor import run_sweep
from mrsim.experiments.store import RunStore
from mrsim.experiments.sweep import load_sweep, plan_sweep
from tests.mrsim.experiments.test_sweep_support import (  # noqa: F401 - fixture
    GRID,
    _links_checked_only_when_netmodels_exists,
    fake_runner,
    write_sweep,
)

ROOT = Path(__file__).resolve().parents[3]


def _plan(tmp_path, body=GRID):
    return plan_sweep(load_sweep(write_sweep(tmp_path / "def", body)))


def _run(plan, out, **kw):
    kw.setdefault("workers", 2)
    return run_sweep(plan, out, runner=fake_runner, progress=io.StringIO(), **kw)


def test_a_sweep_writes_one_row_per_run_with_axes_and_metrics(tmp_path):
    plan = _plan(tmp_path)
    report = _run(plan, tmp_path / "out")
    assert report.ok and report.finished == 12 and report.skipped == 0
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert len(df) == 12 and df["run"].is_unique
    assert list(df["run"]) == [r.run_id for r in plan.runs]  # plan order, not finishing order
    for col in ("descriptor", "link", "seed", "uplink", "keyframe_rate_hz", "ate_rmse_m_joint",
                "ate_rmse_m_joint_online", "ate_rmse_m_joint_odom", "uplink_kbps",
                "keyframes_delivered", "delivered_ratio", "loops_inter", "wall_s",
                "mean_delivery_latency_s", "a.ate_rmse_m", "b.uplink_kbps", "link.spec"):
        assert col in df.columns, col
    row = df.set_index("run").loc[plan.runs[0].run_id]
    assert row["descriptor"] == "orb256" and row["link"] == "64kbps" and row["seed"] == 1
    assert row["keyframes"] == 160  # summed over both robots
    assert row["uplink_kbps"] == pytest.approx((row["a.uplink_kbps"] + row["b.uplink_kbps"]) / 2)
    for run in plan.runs:
        d = tmp_path / "out" / "runs" / run.run_id
        assert (d / "summary.json").is_file() and (d / "messages.csv").is_file()
        assert json.loads((d / "run.json").read_text())["scenario"]["seed"] == run.scenario.seed
    assert not list((tmp_path / "out" / "runs").glob(".stage-*"))
    if (tmp_path / "out" / "results.parquet").exists():
        assert len(pd.read_parquet(tmp_path / "out" / "results.parquet")) == 12


def test_running_again_skips_finished_runs(tmp_path):
    plan = _plan(tmp_path)
    _run(plan, tmp_path / "out")
    first = (tmp_path / "out" / "results.csv").read_text()
    mtimes = {p: p.stat().st_mtime_ns for p in (tmp_path / "out" / "runs").glob("*/summary.json")}
    again = _run(plan, tmp_path / "out")
    assert again.skipped == 12 and again.finished == 0
    assert (tmp_path / "out" / "results.csv").read_text() == first
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes


def test_runs_made_with_other_assets_run_again(tmp_path):
    plan = _plan(tmp_path, GRID.replace("[1, 2]", "[1]"))
    out = tmp_path / "out"
    old = {"vocabulary": "aaaa", "weights": None}
    new = {"vocabulary": "bbbb", "weights": None}
    assert _run(plan, out, assets=lambda sc: old).finished == 6
    store = RunStore(out)
    assert all(store.recorded_assets(r.run_id) == old for r in plan.runs)
    # only brief256's vocabulary changes: its 3 runs are stale, orb256's are kept
    mixed = lambda sc: new if sc.descriptor == "brief256" else old
    stream = io.StringIO()
    again = run_sweep(plan, out, runner=fake_runner, assets=mixed, progress=stream, workers=2)
    assert (again.stale, again.finished, again.skipped) == (3, 3, 3)
    assert "(3 again: their vocabulary or weights changed)" in stream.getvalue()
    for r in plan.runs:
        assert store.recorded_assets(r.run_id) == mixed(r.scenario)
    assert not list((out / "runs").glob(".stage-*"))  # the stale folders were replaced
    assert len(pd.read_csv(out / "results.csv")) == 6
    assert _run(plan, out, assets=mixed).skipped == 6


def test_a_run_recorded_without_assets_is_stale(tmp_path):
    plan = _plan(tmp_path, GRID.replace("[1, 2]", "[1]"))
    out = tmp_path / "out"
    _run(plan, out, assets=lambda sc: {"vocabulary": "v"})
    legacy = out / "runs" / plan.runs[0].run_id / "run.json"
    record = json.loads(legacy.read_text())
    del record["assets"]
    legacy.write_text(json.dumps(record))
    report = _run(plan, out, assets=lambda sc: {"vocabulary": "v"})
    assert (report.stale, report.finished) == (1, 1)


def test_a_worker_with_other_assets_fails_the_run_clearly(tmp_path):
    from mrsim.experiments import executor

    run = _plan(tmp_path, GRID.replace("[1, 2]", "[1]")).runs[0]
    task = executor.RunTask(run.run_id, run.point.values, run.label, run.scenario,
                            {"vocabulary": "not-this-one", "weights": None})
    stage = tmp_path / "stage"
    stage.mkdir()
    outcome = executor.execute(task, executor.scenario_runner, stage)
    assert not outcome.ok
    assert outcome.error.startswith("MrsimError: descriptor 'orb256': this worker")
    assert "the sweep expects {'vocabulary': 'not-this-one'" in outcome.error
    here = executor.scenario_assets(run.scenario)
    assert len(here["vocabulary"]) == 16 and here["weights"] is None  # orb256: shipped, no net


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    plan = _plan(tmp_path, GRID.replace("[1, 2]", "[1, 13]"))
    report = _run(plan, tmp_path / "out")
    assert len(report.failed) == 6 and report.finished == 6 and not report.ok
    failed_id, error = report.failed[0]
    assert error == "RuntimeError: fake failure for seed 13"
    store = RunStore(tmp_path / "out")
    assert "Traceback" in store.error(failed_id) and not store.is_finished(failed_id)
    assert len(pd.read_csv(tmp_path / "out" / "results.csv")) == 6
    again = _run(plan, tmp_path / "out")  # failed runs are tried again
    assert again.skipped == 6 and len(again.failed) == 6


def test_a_run_that_kills_its_worker_fails_alone(tmp_path):
    plan = _plan(tmp_path, GRID.replace("[1, 2]", "[1, 66]"))
    report = _run(plan, tmp_path / "out")
    died = {run_id for run_id, _ in report.failed}
    assert died == {r.run_id for r in plan.runs if r.scenario.seed == 66}
    assert all("worker process died" in e for _, e in report.failed)
    assert report.finished == 6
    assert not list((tmp_path / "out" / "runs").glob(".stage-*"))


def test_a_folder_holding_another_sweep_is_refused_unless_forced(tmp_path):
    _run(_plan(tmp_path), tmp_path / "out")
    other = _plan(tmp_path / "other", GRID.replace("[1, 2]", "[1, 2, 3]"))
    with pytest.raises(MrsimError, match="holds a different sweep .*--force"):
        _run(other, tmp_path / "out")
    report = _run(other, tmp_path / "out", force=True)
    assert report.skipped == 12 and report.finished == 6  # the shared runs are reused
    assert len(pd.read_csv(tmp_path / "out" / "results.csv")) == 18


def test_a_non_empty_folder_without_a_sweep_is_refused(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "thesis.tex").write_text("precious")
    with pytest.raises(MrsimError, match="not empty"):
        _run(_plan(tmp_path), tmp_path / "out")


def test_a_second_sweep_into_the_same_folder_is_refused_while_one_runs(tmp_path):
    store = RunStore(tmp_path / "out")
    with store.locked(), pytest.raises(MrsimError, match="another sweep"):
        _run(_plan(tmp_path), tmp_path / "out")


def test_cache_groups_run_their_first_run_before_the_rest(tmp_path):
    """The first run of a group (same descriptor, data, features) fills the caches alone."""
    from mrsim.experiments.executor import RunOutcome, RunTask, cache_group, drive

    class Backend:  # records what was running when each task started
        def __init__(self):
            self.running, self.finished, self.starts = [], [], []

        def capacity(self):
            return 4

        def submit(self, task):
            self.starts.append((task, list(self.finished)))
            self.running.append(task)
            return task

        def wait(self, futures):
            return [futures[0]]

        def outcome(self, future, task):
            self.running.remove(task)
            self.finished.append(task)
            return RunOutcome(task.run_id, True, 0.0)

    plan = _plan(tmp_path)
    tasks = [RunTask(r.run_id, r.point.values, r.label, r.scenario) for r in plan.runs]
    backend = Backend()
    done = [t.run_id for t, _ in drive(backend, tasks, cache_group)]
    assert sorted(done) == sorted(t.run_id for t in tasks)
    assert len({cache_group(t) for t in tasks}) == 2  # one group per descriptor
    first_of = {}
    for task, finished_then in backend.starts:
        group = cache_group(task)
        if group in first_of:
            assert first_of[group] in finished_then, "started before its group was warm"
        else:
            first_of[group] = task
    assert [len(f) for _, f in backend.starts[:2]] == [0, 0]  # both groups warm up at once


SCRIPT = """\
import io, sys
from pathlib import Path
sys.path.insert(0, {root!r})
from tests.mrsim.experiments.test_sweep_support import fake_runner, install_netmodels_shim
install_netmodels_shim()
from mrsim.experiments.executor import run_sweep
from mrsim.experiments.sweep import load_sweep, plan_sweep
plan = plan_sweep(load_sweep({sweep!r}))
run_sweep(plan, {out!r}, workers=2, runner=fake_runner, progress=sys.stdout,
          results_every_s=0.0)
"""


def test_sigkill_at_any_moment_loses_at_most_the_runs_in_progress(tmp_path):
    sweep = write_sweep(tmp_path / "def", GRID)
    out = tmp_path / "out"
    script = tmp_path / "go.py"
    script.write_text(SCRIPT.format(root=str(ROOT), sweep=str(sweep), out=str(out)))
    env = {**os.environ, "FAKE_RUN_SLEEP_S": "0.3"}
    for wait_for, extra_s in ((1, 0.05), (4, 0.17)):  # kill twice, at different moments
        proc = subprocess.Popen([sys.executable, str(script)], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 60
        while len(list(out.glob("runs/*/summary.json"))) < wait_for:
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.01)
        time.sleep(extra_s)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        _check_consistent(out)
    plan = plan_sweep(load_sweep(sweep))
    finished_before = sum(RunStore(out).is_finished(r.run_id) for r in plan.runs)
    assert 0 < finished_before < 12, "the kills should land mid-sweep"
    report = _run(plan, out)
    assert report.skipped == finished_before and report.finished == 12 - finished_before
    _check_consistent(out)
    assert len(pd.read_csv(out / "results.csv")) == 12


def _check_consistent(out: Path) -> None:
    """Every run folder is complete or marked unfinished; results.csv rows are whole and unique."""
    for d in (out / "runs").iterdir():
        if d.name.startswith(".stage-"):
            continue  # in progress when killed: ignored and cleaned next time
        summary = d / "summary.json"
        if summary.exists():
            json.loads(summary.read_text())
            assert (d / "run.json").is_file() and (d / "messages.csv").is_file()
    if (out / "results.csv").exists():
        df = pd.read_csv(out / "results.csv")
        assert df["run"].is_unique
        if len(df):  # header only when killed before the first row was written: consistent too
            assert not df["ate_rmse_m_joint"].isna().any()
        for run_id in df["run"]:
            assert (out / "runs" / run_id / "summary.json").is_file()


def test_cli_sweep_runs_and_exits_1_when_a_run_fails(tmp_path, monkeypatch, capsys):
    from mrsim.cli import main
    from mrsim.experiments import executor

    monkeypatch.setattr(executor, "scenario_runner", fake_runner)
    sweep = write_sweep(tmp_path / "def", GRID.replace("[1, 2]", "[1]"))
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    assert "6 finished now" in capsys.readouterr().out
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    assert capsys.readouterr().out.count("done ") == 6
    bad = write_sweep(tmp_path / "bad", GRID.replace("[1, 2]", "[13]"))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "bad-out")]) == 1
    assert "fake failure for seed 13" in capsys.readouterr().out
    typo = write_sweep(tmp_path / "typo", GRID.replace("link:", "lnk:"))
    assert main(["sweep", str(typo), "--out", str(tmp_path / "x")]) == 1
    assert "did you mean 'link'" in capsys.readouterr().err


def test_plain_progress_lines_show_done_total_failures_and_eta(tmp_path):
    stream = io.StringIO()
    plan = _plan(tmp_path, GRID.replace("[1, 2]", "[1, 13]"))
    run_sweep(plan, tmp_path / "out", workers=1, runner=fake_runner, progress=stream)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "sweep: 12 runs, 0 already finished, 12 to run"
    assert any(line.startswith("[12/12]") and "| failed 6 | eta 0s" in line for line in lines)
    assert any("FAILED" in line and "seed=13" in line for line in lines)


@pytest.mark.parametrize("processes", [False, pytest.param(True, marks=pytest.mark.slow)],
                         ids=["threads", "worker-processes"])
def test_dask_cluster_runs_the_sweep_and_ships_files_back(tmp_path, processes):
    """In-process threads, or worker processes of their own (the task and its runner travel
    pickled): the same sweep, its files shipped back."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1 + processes, threads_per_worker=2 - processes,
                                  processes=processes, dashboard_address=None) as cluster:
        plan = _plan(tmp_path, GRID.replace("[1, 2]", "[1, 13]"))
        report = _run(plan, tmp_path / "out", scheduler=cluster.scheduler_address)
    assert report.finished == 6 and len(report.failed) == 6
    store = RunStore(tmp_path / "out")
    ok = [r for r in plan.runs if r.scenario.seed == 1]
    assert all((store.run_dir(r.run_id) / "messages.csv").is_file() for r in ok)
    assert "fake failure" in store.error(report.failed[0][0])
    assert len(pd.read_csv(tmp_path / "out" / "results.csv")) == 6


def test_result_rows_keep_summary_totals_and_count_loops_once(tmp_path):
    from mrsim.experiments.store import RunRecord, count_loops, result_row

    loops = tmp_path / "loops.csv"
    loops.write_text("t_s,robot_a,kf_a,robot_b,kf_b,kind,inliers,accepted,reason,true_loop\n"
                     "1,a,0,b,5,inter,40,1,ok,1\n2,a,1,a,9,intra,50,1,ok,1\n"
                     "3,a,2,b,7,inter,9,0,few,0\n")
    robots = [{"name": n, "keyframes": 10, "keyframes_delivered": 5, "uplink_kbps": k,
               "loops_inter": 1, "loops_false": 0, "mean_delivery_latency_s": lat}
              for n, k, lat in (("a", 100.0, 0.2), ("b", 300.0, 0.4))]
    record = RunRecord("abc", {"link": "64kbps"}, "", {"loops_false": 3, "robots": robots},
                       {"network": {"uplink": "64kbps"}}, count_loops(loops))
    row = result_row(record)
    assert row["loops_inter"] == 1 and row["loops_intra"] == 1  # not 2: both robots count it
    assert row["loops_false"] == 3  # the summary's own total wins over the robots' sum
    assert row["uplink_kbps"] == 200.0 and row["uplink_kbps_total"] == 400.0
    assert row["delivered_ratio"] == 0.5 and row["mean_delivery_latency_s"] == pytest.approx(0.3)
    assert row["link_rate_bps"] == 64000 and row["a.uplink_kbps"] == 100.0


def test_a_terminal_gets_a_progress_bar(tmp_path):
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    plan = _plan(tmp_path, GRID.replace("[1, 2]", "[1, 13]"))
    run_sweep(plan, tmp_path / "out", workers=2, runner=fake_runner, progress=stream)
    text = stream.getvalue()
    assert "sweep: 100%" in text and "12/12" in text and "failed=6" in text
    assert "FAILED" in text and "fake failure for seed 13" in text
