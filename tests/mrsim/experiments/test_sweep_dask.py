"""Distributed sweeps without a deployment: scheduler addresses, project versions, feature
extraction in daemonic processes, lost connections, and concurrent writers of one cache entry.
(The tests that start `dask scheduler` and `dask worker` are in test_sweep_dask_deploy.py.)"""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from mrsim.errors import ConfigError, MrsimError
from mrsim.experiments import executor
from mrsim.experiments.dask_backend import SCHEMES, check_scheduler_address
from mrsim.experiments.executor import Lost, RunOutcome, RunTask, cache_group, drive
from mrsim.experiments.sweep import load_sweep, plan_sweep
from mrsim.experiments.version import package_roots, project_version, source_digest
from tests.mrsim.experiments.test_sweep_support import (  # noqa: F401 - fixture
    _links_checked_only_when_netmodels_exists,
    assert_same_run_files,
    fake_runner,
    write_sweep,
)

ROOT = Path(__file__).resolve().parents[3]
GRID = "base: tiny.yaml\naxes:\n  descriptor: [orb256, brief256]\n  seed: [1, 2, 3]\n"


# --- scheduler addresses ----------------------------------------------------------------


@pytest.mark.parametrize("address", [
    "tcp://127.0.0.1:8786", "tcp://head-node.cluster:8786", "tls://10.0.0.5:8786",
    "tcp://[::1]:8786", "ucx://10.0.0.5:13337", "ws://10.0.0.5:8786", "wss://h:443",
    "inproc://10.0.0.5/1234/1",
])
def test_dask_addresses_are_accepted(address):
    assert check_scheduler_address(address) == address


@pytest.mark.parametrize("address, says", [
    ("127.0.0.1:8786", "expected SCHEME://HOST:PORT"),
    ("http://127.0.0.1:8786", "unknown scheme 'http'"),
    ("tcp://127.0.0.1", "expected tcp://HOST:PORT"),
    ("tcp://127.0.0.1:99999", "PORT in 1..65535"),
    ("tcp://127.0.0.1:0", "PORT in 1..65535"),
    ("tcp://:8786", "expected tcp://HOST:PORT"),
    ("tcp://a b:8786", "expected tcp://HOST:PORT"),
    ("inproc://", "an inproc:// address names a scheduler"),
])
def test_a_malformed_scheduler_address_is_one_line_naming_it(address, says):
    with pytest.raises(ConfigError) as err:
        check_scheduler_address(address)
    text = str(err.value)
    assert says in text and f"'{address}'" in text and "\n" not in text
    if "scheme" in says or "SCHEME" in says:
        assert all(s in text for s in SCHEMES)


def test_the_cli_refuses_a_bad_address_before_writing_anything(tmp_path, capsys):
    from mrsim.cli import main

    sweep = write_sweep(tmp_path / "def", GRID)
    t0 = time.monotonic()
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"),
                 "--scheduler", "localhost:8786"]) == 1
    err = capsys.readouterr().err
    assert time.monotonic() - t0 < 5
    assert err.count("\n") == 1 and "mrsim: error: --scheduler 'localhost:8786'" in err
    assert "e.g. tcp://10.0.0.5:8786" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("wait", ["0", "-5", "nan"])
def test_the_cli_refuses_a_scheduler_wait_that_is_not_positive(tmp_path, capsys, wait):
    from mrsim.cli import main

    sweep = write_sweep(tmp_path / "def", GRID)
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"),
                 "--scheduler", "tcp://127.0.0.1:8786", "--scheduler-wait", wait]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheduler-wait:" in err and "positive number" in err
    assert not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_one_line_from_the_cli_within_seconds(tmp_path, capsys):
    """The connection attempt gives up after 5 s; the rest is planning and importing Dask
    (5.1 s in all measured here with Dask already imported, 10.1 s once at load average 25
    on 2 cores: the bound leaves room for that)."""
    from mrsim.cli import main

    sweep = write_sweep(tmp_path / "def", GRID)
    t0 = time.monotonic()
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"),
                 "--scheduler", "tcp://127.0.0.1:9"]) == 1
    assert time.monotonic() - t0 < 20
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("mrsim: error: --scheduler tcp://127.0.0.1:9: cannot reach a Dask "
                          "scheduler within 5 s")


# --- project version ---------------------------------------------------------------------


def test_the_project_version_is_the_package_version_and_a_digest_of_the_code(tmp_path):
    from mrsim import __version__

    version = project_version()
    assert version.startswith(f"{__version__}+src.") and len(version.split(".")[-1]) == 12
    assert [p.name for p in package_roots()] == ["mrsim", "netmodels", "descriptors"]
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "m.py").write_text("x = 1\n")
    (pkg / "data.npz").write_bytes(b"not code")
    first = source_digest([pkg])
    (pkg / "data.npz").write_bytes(b"other data")  # data files have digests of their own
    assert source_digest([pkg]) == first
    (pkg / "sub" / "m.py").write_text("x = 2\n")
    assert source_digest([pkg]) != first
    (pkg / "sub" / "m.py").write_text("x = 1\n")
    assert source_digest([pkg]) == first
    (pkg / "sub" / "m.py").rename(pkg / "sub" / "n.py")  # a renamed module is other code
    assert source_digest([pkg]) != first


def test_a_worker_with_another_project_version_fails_its_run_naming_both(tmp_path):
    plan = plan_sweep(load_sweep(write_sweep(tmp_path / "def", GRID)))
    run = plan.runs[0]
    theirs = "0.0.9+src.0123456789ab"
    task = RunTask(run.run_id, run.point.values, run.label, run.scenario, None, theirs)
    stage = tmp_path / "stage"
    stage.mkdir()
    outcome = executor.execute(task, fake_runner, stage)
    assert not outcome.ok and "\n" not in outcome.error
    assert (f"runs mrsim {project_version()}, the sweep was started with mrsim {theirs}"
            in outcome.error)
    assert not (stage / "summary.json").exists()
    assert json.loads((stage / "run.json").read_text())["project"] == project_version()
    same = RunTask(run.run_id, run.point.values, run.label, run.scenario, None, project_version())
    (tmp_path / "ok").mkdir()
    assert executor.execute(same, fake_runner, tmp_path / "ok").ok


def test_run_json_records_the_project_version(tmp_path):
    import io

    plan = plan_sweep(load_sweep(write_sweep(tmp_path / "def", GRID)))
    executor.run_sweep(plan, tmp_path / "out", workers=1, runner=fake_runner,
                       progress=io.StringIO())
    for run in plan.runs:
        record = json.loads((tmp_path / "out" / "runs" / run.run_id / "run.json").read_text())
        assert record["project"] == project_version()


# --- feature extraction where a pool is not allowed --------------------------------------


class _Features:
    """A stand-in feature store: records which process extracted each frame."""

    def __init__(self, n: int):
        self.n, self.done = n, {}

    def is_cached(self, i: int) -> bool:
        return i in self.done

    def get(self, i: int):
        self.done[i] = os.getpid()


class _Prepared:
    def __init__(self, features, n):
        self.features, self.frames, self.keyframes = features, list(range(n)), list(range(n))


def _prefetch_in_this_process(conn) -> None:
    from mrsim.prefetch import MIN_POOL_KEYFRAMES, nested_processes_allowed, prefetch_features

    n = 2 * MIN_POOL_KEYFRAMES
    store = _Features(n)
    try:
        count = prefetch_features([_Prepared(store, n)], sc=None, workers=4)
        conn.send((nested_processes_allowed(), count, set(store.done.values()), os.getpid()))
    except BaseException as exc:  # noqa: BLE001 - reported to the test
        conn.send(repr(exc))


def test_a_daemonic_process_extracts_the_features_itself():
    """A daemonic process may not start a pool: prefetch extracts in that process instead
    (before issue 16: AssertionError: daemonic processes are not allowed to have children)."""
    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_prefetch_in_this_process, args=(child,), daemon=True)
    proc.start()
    got = parent.recv() if parent.poll(60) else "no answer"
    proc.join(10)
    assert isinstance(got, tuple), got
    allowed, count, pids, pid = got
    assert not allowed and count > 0 and pids == {pid}


def test_a_dask_worker_extracts_the_features_itself():
    """In a Dask worker (threads here) Dask's parallelism is the only level."""
    distributed = pytest.importorskip("distributed")
    from mrsim.prefetch import in_dask_worker, nested_processes_allowed

    assert not in_dask_worker() and nested_processes_allowed()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster, set_as_default=False) as client:
        assert client.submit(nested_processes_allowed, pure=False).result() is False
        assert client.submit(in_dask_worker, pure=False).result() is True


def _run_tiny(out: Path, cache: Path, workers: int | None, conn=None) -> None:
    os.environ["MRSIM_CACHE"] = str(cache)
    from mrsim.config.scenario import load_scenario
    from mrsim.runner import run_scenario

    sc = load_scenario(ROOT / "scenarios" / "tiny.yaml", {"duration_s": 6})
    try:
        run_scenario(sc, out, quiet=True, workers=workers)
        if conn is not None:
            conn.send("ok")
    except BaseException as exc:  # noqa: BLE001 - reported to the test
        if conn is None:
            raise
        conn.send(repr(exc))


@pytest.mark.slow
def test_mrsim_run_in_a_daemonic_process_gives_the_same_files_as_with_a_pool(tmp_path):
    """Cold caches both: a pool of 2 extracts in one, the daemonic process itself in the other."""
    from mrsim.prefetch import MIN_POOL_KEYFRAMES

    _run_tiny(tmp_path / "pool", tmp_path / "cache-pool", workers=2)
    summary = json.loads((tmp_path / "pool" / "summary.json").read_text())
    assert sum(r["keyframes"] for r in summary["robots"]) >= MIN_POOL_KEYFRAMES  # pool used
    ctx = multiprocessing.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_run_tiny, args=(tmp_path / "daemon", tmp_path / "cache-daemon",
                                               None, child), daemon=True)
    proc.start()
    assert (parent.recv() if parent.poll(300) else "no answer") == "ok"
    proc.join(30)
    assert_same_run_files(tmp_path / "pool", tmp_path / "daemon")


# --- lost connections ----------------------------------------------------------------------


def test_runs_lost_with_the_connection_are_submitted_again_once(tmp_path):
    """A Lost outcome is not a result: the run goes back to the queue (its group's warm-up
    included) and is yielded exactly once."""
    plan = plan_sweep(load_sweep(write_sweep(tmp_path / "def", GRID)))
    tasks = [RunTask(r.run_id, r.point.values, r.label, r.scenario) for r in plan.runs]

    class Flaky:  # the first two outcomes are lost: both groups' warm-up runs
        def __init__(self):
            self.submitted, self.to_lose, self.waits = [], 2, 0

        def capacity(self):
            return 3

        def submit(self, task):
            self.submitted.append(task.run_id)
            return len(self.submitted)

        def wait(self, futures):
            self.waits += 1
            assert futures and self.waits < 100, "nothing in flight: the sweep is stuck"
            return list(futures)

        def outcome(self, future, task):
            if self.to_lose:
                self.to_lose -= 1
                raise Lost()
            return RunOutcome(task.run_id, True, 0.0)

    backend = Flaky()
    done = [t.run_id for t, _ in drive(backend, tasks, cache_group)]
    assert sorted(done) == sorted(t.run_id for t in tasks) and len(done) == len(set(done))
    assert len(backend.submitted) == len(tasks) + 2  # the two lost ones went again


def test_a_scheduler_without_workers_stops_the_sweep_with_one_line(tmp_path):
    """Dask workers shut down with their scheduler; a restarted one has none. After the wait,
    one line says so, the finished runs are kept and the same command finishes the rest."""
    distributed = pytest.importorskip("distributed")
    import io

    plan = plan_sweep(load_sweep(write_sweep(tmp_path / "def", GRID)))
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as c:
        t0 = time.monotonic()
        with pytest.raises(MrsimError) as err:
            executor.run_sweep(plan, tmp_path / "out", runner=fake_runner, progress=io.StringIO(),
                               scheduler=c.scheduler_address, scheduler_wait_s=1.0)
        assert time.monotonic() - t0 < 20
    text = str(err.value)
    assert "\n" not in text and "has had no workers for 1 s" in text
    assert "0 runs finished now and are kept, 6 did not run: run the same command again" in text
    assert (tmp_path / "out" / "results.csv").is_file()
    assert not list((tmp_path / "out" / "runs").glob(".stage-*"))
    again = executor.run_sweep(plan, tmp_path / "out", runner=fake_runner, workers=1,
                               progress=io.StringIO())
    assert again.finished == 6 and again.ok


# --- one $MRSIM_CACHE shared by several writers --------------------------------------------


def _write_same_entries(root: str, kind: str, rounds: int, seed: int, conn) -> None:
    from mrsim.cache import ArrayCache
    from mrsim.data.synth.cache import FrameCache

    rng = np.random.default_rng(seed)
    bad = hits = 0
    for r in range(rounds):
        k = int(rng.integers(4))
        image = _frame(k)
        if kind == "arrays":
            cache = ArrayCache("features", root=Path(root))
            got = cache.get({"k": k})
            hits += got is not None
            bad += got is not None and not np.array_equal(got["v"], image)
            cache.put({"k": k}, {"v": image})
        else:
            cache = FrameCache(root=Path(root), budget_bytes=1 << 30)
            got = cache.get({"k": k}, image.shape)
            hits += got is not None
            bad += got is not None and not np.array_equal(got, image)
            cache.put({"k": k}, image)
    conn.send((bad, hits))


def _frame(k: int) -> np.ndarray:
    return np.random.default_rng(k).integers(0, 255, (120, 160), dtype=np.uint8)


@pytest.mark.parametrize("kind", ["arrays", "frames"])
def test_concurrent_writers_of_the_same_entries_never_expose_a_partial_one(tmp_path, kind):
    """Workers on several nodes sharing one $MRSIM_CACHE write the same entries at the same
    time: every read is a miss or the whole, verified entry; nothing but entries is left."""
    ctx = multiprocessing.get_context("fork")
    pipes, procs = [], []
    for seed in range(3):
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_write_same_entries,
                           args=(str(tmp_path), kind, 150, seed, child))
        proc.start()
        pipes.append(parent)
        procs.append(proc)
    got = [p.recv() if p.poll(120) else "no answer" for p in pipes]
    for proc in procs:
        proc.join(10)
    assert [g[0] for g in got] == [0, 0, 0], got  # no read returned other bytes
    assert all(g[1] > 100 for g in got), got  # and most reads did hit a whole entry
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) == 4 and not [p for p in files if p.name.startswith(".")]  # no temp files
    from mrsim.cache import ArrayCache
    from mrsim.data.synth.cache import FrameCache

    for k in range(4):
        if kind == "arrays":
            np.testing.assert_array_equal(ArrayCache("features", root=tmp_path)
                                          .get({"k": k})["v"], _frame(k))
        else:
            np.testing.assert_array_equal(FrameCache(root=tmp_path, budget_bytes=1 << 30)
                                          .get({"k": k}, (120, 160)), _frame(k))


def test_separate_caches_per_node_fill_independently(tmp_path):
    """Each node's own cache: an entry one node wrote is a miss on the other, and both nodes'
    entries hold the same bytes (content-addressed: the same key is the same file name)."""
    from mrsim.cache import ArrayCache

    a, b = ArrayCache("features", root=tmp_path / "a"), ArrayCache("features", root=tmp_path / "b")
    a.put({"k": 1}, {"v": _frame(1)})
    assert b.get({"k": 1}) is None
    b.put({"k": 1}, {"v": _frame(1)})
    assert a.path({"k": 1}).relative_to(tmp_path / "a") == b.path({"k": 1}).relative_to(
        tmp_path / "b")
    assert a.path({"k": 1}).read_bytes() == b.path({"k": 1}).read_bytes()
    shutil.rmtree(tmp_path / "a")
    assert a.get({"k": 1}) is None and b.get({"k": 1}) is not None
