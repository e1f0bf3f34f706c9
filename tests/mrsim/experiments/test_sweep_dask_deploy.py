"""Sweeps on Dask deployed the way users deploy it: `dask scheduler` and `dask worker ADDRESS
--nworkers 2 --nthreads 1` (nanny, daemonic worker processes) started as subprocesses with an
empty $MRSIM_CACHE. Every process a test starts is stopped by its id (and its children's), even
when the test fails; the finalisers check that none is left. (Editing the packages' code while
one of these tests runs fails it, by design: its workers then run other code than the sweep.)"""

from __future__ import annotations

import io
import json
import shutil
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from mrsim.errors import MrsimError
from mrsim.experiments.executor import run_sweep
from mrsim.experiments.store import RunStore
from mrsim.experiments.sweep import load_sweep, plan_sweep
from tests.mrsim.experiments.test_sweep_support import (  # noqa: F401 - fixture
    _links_checked_only_when_netmodels_exists,
    assert_same_run_files,
    fake_runner,
    write_sweep,
)

pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")

from mrsim.experiments.deploy import LocalDeployment  # noqa: E402 - after the skips

ROOT = Path(__file__).resolve().parents[3]
FAKE_SLEEP_S = 1.0  # a fake run's length on the workers (the real runner ignores it)
GRID = """\
base: tiny.yaml
axes:
  descriptor: [orb256, brief256]
  link: [64kbps, unlimited]
  seed: [1, 2]
"""


def _deployment(folder: Path, **env) -> LocalDeployment:
    (folder / "marks").mkdir(parents=True, exist_ok=True)
    return LocalDeployment(folder, env={"FAKE_RUN_SLEEP_S": str(FAKE_SLEEP_S),
                                        "FAKE_RUN_MARK_DIR": str(folder / "marks"), **env})


def _stop_and_check(dep: LocalDeployment) -> None:
    dep.stop()
    left = dep.still_running()
    assert not left, f"processes left running: {left}"


@pytest.fixture
def cluster(tmp_path):
    """One scheduler and `dask worker --nworkers 2 --nthreads 1`, with an empty cache. One
    per test: workers keep the project version of the code they loaded, so a module-wide
    cluster would fail the later tests whenever the code was edited meanwhile."""
    folder = tmp_path / "deployment"
    (folder / "cache").mkdir(parents=True)
    dep = _deployment(folder, MRSIM_CACHE=str(folder / "cache"))
    try:
        dep.start_scheduler(idle_timeout_s=600)
        dep.start_workers(2, 1)
        yield dep
    finally:
        _stop_and_check(dep)


def _real_sweep(folder: Path, body: str):
    path = folder / "sweep.yaml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(body.format(tiny=ROOT / "scenarios" / "tiny.yaml"))
    return plan_sweep(load_sweep(path))


@pytest.mark.parametrize("local_cache", [
    "the workers' cache", pytest.param("a cold cache of its own", marks=pytest.mark.slow)])
def test_a_real_sweep_on_nanny_workers_with_a_cold_cache_matches_a_local_sweep(
        cluster, tmp_path, monkeypatch, local_cache):
    """Before issue 16 every run failed here: the cold-cache extraction started a process
    pool inside the daemonic worker process. The local sweep reads the features the workers
    extracted (in their own processes) or, slow, extracts them again with a process pool.
    Then the workers' asset check, over the same deployment."""
    from mrsim.prefetch import MIN_POOL_KEYFRAMES

    if local_cache == "the workers' cache":
        monkeypatch.setenv("MRSIM_CACHE", str(cluster.folder / "cache"))
    else:
        monkeypatch.setenv("MRSIM_CACHE", str(tmp_path / "local-cache"))
        for entry in (cluster.folder / "cache").iterdir():  # the workers' cache cold again
            shutil.rmtree(entry)

    assert not any((cluster.folder / "cache").iterdir()), "the workers' cache should be cold"
    plan = _real_sweep(tmp_path / "def", """\
base: {tiny}
set: {{duration_s: 5}}
axes:
  link: [64kbps, unlimited]
""")
    report = run_sweep(plan, tmp_path / "dask", scheduler=cluster.address, progress=io.StringIO())
    assert report.ok and report.finished == 2, report.failed
    assert any((cluster.folder / "cache").iterdir())  # the workers filled their cache
    store = RunStore(tmp_path / "dask")
    worker_pids = set(cluster.worker_pids())
    for run in plan.runs:
        record = json.loads((store.run_dir(run.run_id) / "run.json").read_text())
        assert record["pid"] in worker_pids  # ran in a nanny's (daemonic) worker process
        summary = store.read(run.run_id).summary
        assert sum(r["keyframes"] for r in summary["robots"]) >= MIN_POOL_KEYFRAMES

    local = run_sweep(plan, tmp_path / "local", workers=1, progress=io.StringIO())
    assert local.ok and local.finished == 2
    for run in plan.runs:
        assert_same_run_files(store.run_dir(run.run_id),
                              RunStore(tmp_path / "local").run_dir(run.run_id))
    dask_csv = pd.read_csv(tmp_path / "dask" / "results.csv").drop(columns="wall_s")
    local_csv = pd.read_csv(tmp_path / "local" / "results.csv").drop(columns="wall_s")
    pd.testing.assert_frame_equal(dask_csv, local_csv)

    # the same workers, a sweep that expects other asset digests than their files have (as
    # with a worker holding another vocabulary): each run fails at once, one line naming both
    expected = {"vocabulary": "0000000000000000", "weights": None}
    other = run_sweep(plan, tmp_path / "other-assets", scheduler=cluster.address,
                      progress=io.StringIO(), assets=lambda sc: expected)
    assert len(other.failed) == 2 and other.finished == 0
    for _, error in other.failed:
        assert error.startswith("MrsimError: descriptor 'brief256': this worker (")
        assert "the sweep expects {'vocabulary': '0000000000000000'" in error
        assert "give every worker the same vocabularies and weights" in error


@pytest.mark.slow
def test_nodes_with_a_cache_each_give_the_same_results_as_a_local_sweep(tmp_path, monkeypatch):
    """Two "nodes" (`dask worker --nworkers 1` each, with its own empty $MRSIM_CACHE): each
    fills its own cache with what it meets, and the files match a local sweep's."""
    dep = _deployment(tmp_path / "deploy")
    try:
        dep.start_scheduler(idle_timeout_s=600)
        for node in ("node1", "node2"):
            (tmp_path / node).mkdir()
            dep.start_workers(1, 1, env={"MRSIM_CACHE": str(tmp_path / node)}, name=node)
        plan = _real_sweep(tmp_path / "def", """\
base: {tiny}
set: {{duration_s: 5}}
axes:
  descriptor: [brief256, orb256]
  link: [64kbps, unlimited]
""")
        report = run_sweep(plan, tmp_path / "dask", scheduler=dep.address,
                           progress=io.StringIO())
        pids = {json.loads((RunStore(tmp_path / "dask").run_dir(r.run_id) / "run.json")
                            .read_text())["pid"] for r in plan.runs}
    finally:
        _stop_and_check(dep)
    assert report.ok and report.finished == 4, report.failed
    assert len(pids) == 2  # both nodes ran runs
    assert all(any((tmp_path / node / "features").rglob("*.arr")) for node in ("node1", "node2"))
    monkeypatch.setenv("MRSIM_CACHE", str(tmp_path / "local-cache"))
    local = run_sweep(plan, tmp_path / "local", workers=1, progress=io.StringIO())
    assert local.ok
    for run in plan.runs:
        assert_same_run_files(RunStore(tmp_path / "dask").run_dir(run.run_id),
                              RunStore(tmp_path / "local").run_dir(run.run_id))


def test_a_worker_killed_mid_run_has_its_run_done_again_elsewhere(cluster, tmp_path):
    marks = cluster.folder / "marks"
    plan = plan_sweep(load_sweep(write_sweep(tmp_path / "def", GRID)))
    out = tmp_path / "out"
    killed: list[tuple[str, int]] = []

    def kill_the_first_running_worker():
        deadline = time.monotonic() + 120
        while not killed and time.monotonic() < deadline:
            for mark in marks.iterdir():
                run_id, pid = mark.name.rsplit("-", 1)
                psutil.Process(int(pid)).send_signal(signal.SIGKILL)
                killed.append((run_id, int(pid)))
                break
            time.sleep(0.05)

    killer = threading.Thread(target=kill_the_first_running_worker, daemon=True)
    killer.start()
    report = run_sweep(plan, out, scheduler=cluster.address, runner=fake_runner,
                       progress=io.StringIO())
    killer.join(10)
    assert killed, "no run started"
    run_id, pid = killed[0]
    assert report.ok and report.finished == 8, report.failed
    again = [m for m in marks.iterdir() if m.name.startswith(run_id)]
    assert len(again) == 2  # killed once, then run to its end by another worker process
    assert json.loads((out / "runs" / run_id / "run.json").read_text())["pid"] != pid
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 8 and df["run"].is_unique
    assert not list((out / "runs").glob(".stage-*"))
    for d in (out / "runs").iterdir():
        assert sorted(p.name for p in d.iterdir()) == ["messages.csv", "run.json",
                                                       "summary.json"]
    cluster.wait_for_workers(2, 60)  # the nanny restarted the killed worker
    # whose replacement cleared its scratch folder, the half-written run with it
    assert not list(cluster.folder.glob(f"scratch-*/**/mrsim-{run_id}-*"))


@pytest.mark.slow
def test_a_restarted_scheduler_stops_the_sweep_or_is_reconnected_to_and_a_rerun_finishes(
        tmp_path):
    """Kill the scheduler mid-sweep and start it again on the same port: its workers have
    shut down with it, so the sweep stops with one line after the wait; started again with
    workers, the same sweep finishes the rest, and survives a second restart (this time with
    workers coming back) by reconnecting."""
    dep = _deployment(tmp_path / "dask")
    try:
        address = dep.start_scheduler(idle_timeout_s=600)
        port = int(address.rsplit(":", 1)[1])
        dep.start_workers(2, 1)
        plan = plan_sweep(load_sweep(write_sweep(tmp_path / "def", GRID)))
        out = tmp_path / "out"

        def restart_after(n_done: int, workers: bool) -> threading.Thread:
            def go():
                deadline = time.monotonic() + 120
                while (len(list(out.glob("runs/*/summary.json"))) < n_done
                       and time.monotonic() < deadline):
                    time.sleep(0.05)
                dep.kill(dep.scheduler)
                dep.start_scheduler(port, idle_timeout_s=600)
                if workers:
                    for old in dep.workers:  # closed themselves when the scheduler went
                        old.wait(timeout=60)
                    dep.workers.clear()
                    dep.start_workers(2, 1, wait_s=None)

            thread = threading.Thread(target=go, daemon=True)
            thread.start()
            return thread

        chaos = restart_after(1, workers=False)
        with pytest.raises(MrsimError) as err:
            run_sweep(plan, out, scheduler=address, runner=fake_runner, progress=io.StringIO(),
                      scheduler_wait_s=5)
        chaos.join(60)
        text = str(err.value)
        assert "\n" not in text and "has had no workers for 5 s" in text
        assert "run the same command again to finish them" in text
        finished = sum(RunStore(out).is_finished(r.run_id) for r in plan.runs)
        assert 1 <= finished < 8
        for old in dep.workers:
            old.wait(timeout=60)
        dep.workers.clear()
        dep.start_workers(2, 1)

        chaos = restart_after(finished + 1, workers=True)
        report = run_sweep(plan, out, scheduler=address, runner=fake_runner,
                           progress=io.StringIO(), scheduler_wait_s=60)
        chaos.join(60)
        assert report.ok and report.skipped == finished and report.finished == 8 - finished
        df = pd.read_csv(out / "results.csv")
        assert len(df) == 8 and df["run"].is_unique
        assert not list((out / "runs").glob(".stage-*"))
    finally:
        _stop_and_check(dep)


def _code_copy_with_a_change(dest: Path) -> Path:
    """The three packages' Python files, one of them changed: another project version."""
    import mrsim
    from mrsim.experiments.version import package_roots

    for root in package_roots():
        shutil.copytree(root, dest / root.name, ignore=lambda d, names: [
            n for n in names if not n.endswith(".py") and not (Path(d) / n).is_dir()
            or n == "__pycache__"])
    init = dest / "mrsim" / "__init__.py"
    init.write_text(Path(mrsim.__file__).read_text() + "# another checkout\n")
    return dest


@pytest.mark.slow
def test_a_worker_with_other_code_fails_its_runs_with_one_line_naming_both_versions(tmp_path):
    from mrsim.experiments.version import project_version

    code = _code_copy_with_a_change(tmp_path / "other-checkout")
    dep = _deployment(tmp_path / "dask")
    try:
        address = dep.start_scheduler(idle_timeout_s=600)
        dep.start_workers(1, 1, env={"PYTHONPATH": f"{code}:{ROOT}"})
        plan = plan_sweep(load_sweep(write_sweep(tmp_path / "def", GRID)))
        report = run_sweep(plan, tmp_path / "out", scheduler=address, runner=fake_runner,
                           progress=io.StringIO())
    finally:
        _stop_and_check(dep)
    assert report.finished == 0 and len(report.failed) == 8
    ours = project_version()
    for _, error in report.failed:
        assert error.startswith("MrsimError: this worker (") and "\n" not in error
        assert f"the sweep was started with mrsim {ours}" in error
        theirs = error.split(" runs mrsim ")[1].split(",")[0]
        assert theirs != ours and theirs.startswith(ours.split("+")[0] + "+src.")
