"""Sweep speed: what the machinery adds per run, a 100-run sweep of tiny.yaml, and Dask.

    python benchmarks/bench_sweep.py                 # machinery overhead only (no simulation)
    python benchmarks/bench_sweep.py --real          # + 100 real runs of scenarios/tiny.yaml, warm
    python benchmarks/bench_sweep.py --real --runs 20 --workers 2
    python benchmarks/bench_sweep.py --scheduler     # runs per minute on Dask, 1 and 2 workers
    python benchmarks/bench_sweep.py --scheduler tcp://HEAD:8786   # on a running cluster

Targets: a 100-run sweep of tiny.yaml in <= 60 s wall with 2 workers, warm (issue 15; issue 6
asked for <= 5 minutes); the sweep machinery adds <= 1 s per run. The overhead figure runs the
full machinery (planning, process pool, stage folders, atomic commits, results.csv rewrites)
around a runner that only writes a summary, so everything it measures is machinery. ``--real``
first makes one run of each descriptor of the grid (untimed: it fills the frame and feature
caches the timed sweep reads, as a warm sweep finds them), then times the whole sweep in a
fresh results folder: planning, worker start-up and every run. Each line gives the wall time,
the CPU time of this process and its workers, and the load average (other processes on the
machine lengthen the wall time; measure quietly).

``--scheduler`` (issue 16) starts its own ``dask scheduler`` and ``dask worker --nworkers N
--nthreads 1`` (N = 1, then 2) on this machine, or uses the given address as it is, and prints
real tiny.yaml runs per minute (``--runs``, default 10, with warm caches: one run per cache group
is made first, untimed) and the Dask machinery's overhead per run (null runner).
"""

from __future__ import annotations

import argparse
import io
import os
import resource
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def grid_yaml(base: Path, runs: int) -> str:
    """A tiny.yaml grid of about ``runs`` runs: 2 descriptors x 5 links x seeds."""
    seeds = max(1, round(runs / 10))
    return (f"name: bench\nbase: {base}\naxes:\n  descriptor: [brief256, orb256]\n"
            "  link: [64kbps, 256kbps, 1Mbps, 4Mbps, unlimited]\n"
            f"  seed: [{', '.join(str(s) for s in range(1, seeds + 1))}]\n")


def null_runner(scenario, out_dir: Path) -> dict:
    robots = [{"name": r.name, "sequence": r.source, "ate_rmse_m": 0.1, "ate_rmse_m_online": 0.1,
               "ate_rmse_m_odom": 0.2, "keyframes": 10, "keyframes_delivered": 10,
               "uplink_bytes": 1, "uplink_kbps": 1.0, "downlink_bytes": 0, "loops_intra": 0,
               "loops_inter": 0, "loops_rejected": 0, "loops_false": 0,
               "mean_delivery_latency_s": 0.0} for r in scenario.robots]
    return {"scenario": scenario.name, "descriptor": scenario.descriptor, "seed": scenario.seed,
            "ate_rmse_m_joint": 0.1, "ate_rmse_m_joint_odom": 0.2,
            "ate_rmse_m_joint_online": 0.1, "wall_s": 0.0, "robots": robots}


def cpu_s() -> float:
    """CPU seconds of this process and its waited-for children (the sweep's workers)."""
    own, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def warm_caches(workers: int | None = None, scheduler: str | None = None) -> None:
    """One run per descriptor of the grid (what a warm sweep finds in the caches), untimed."""
    from mrsim.experiments.executor import run_sweep
    from mrsim.experiments.sweep import load_sweep, plan_sweep

    with tempfile.TemporaryDirectory(prefix="bench-sweep-warm-") as tmp:
        warm = Path(tmp) / "warm.yaml"
        warm.write_text(f"name: warm\nbase: {ROOT / 'scenarios' / 'tiny.yaml'}\n"
                        "axes:\n  descriptor: [brief256, orb256]\n")
        run_sweep(plan_sweep(load_sweep(warm)), Path(tmp) / "out", workers=workers,
                  scheduler=scheduler, progress=io.StringIO())


def bench(runs: int, workers: int, runner, label: str, target_s: float | None = None) -> None:
    from mrsim.experiments.executor import run_sweep
    from mrsim.experiments.sweep import load_sweep, plan_sweep

    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        sweep = Path(tmp) / "sweep.yaml"
        sweep.write_text(grid_yaml(ROOT / "scenarios" / "tiny.yaml", runs))
        cpu0, t0 = cpu_s(), time.perf_counter()
        plan = plan_sweep(load_sweep(sweep))
        plan_s = time.perf_counter() - t0
        report = run_sweep(plan, Path(tmp) / "out", workers=workers, runner=runner,
                           progress=io.StringIO())
        total_s, total_cpu_s = time.perf_counter() - t0, cpu_s() - cpu0
        again_t0 = time.perf_counter()
        run_sweep(plan, Path(tmp) / "out", workers=workers, runner=runner, progress=io.StringIO())
        resume_s = time.perf_counter() - again_t0
    n = report.total
    verdict = ""
    if target_s is not None:
        verdict = (f"; target <= {target_s:.0f} s for 100 runs on 2 workers: "
                   f"{'met' if total_s <= target_s else 'NOT met'}"
                   if (n, workers) == (100, 2) else "; the target is for 100 runs on 2 workers")
    print(f"{label}: {n} runs, {workers} workers: {total_s:.1f} s wall "
          f"({total_s / n * 1000:.0f} ms per run, {total_s * workers / n * 1000:.0f} ms per run "
          f"per worker), CPU {total_cpu_s:.1f} s ({total_cpu_s / n * 1000:.0f} ms per run), "
          f"planning {plan_s:.2f} s, {len(report.failed)} failed; re-running the finished "
          f"sweep: {resume_s:.2f} s; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores{verdict}")
    for run_id, error in report.failed[:3]:
        print(f"  failed {run_id}: {error}")


def dask_throughput(address: str, runs: int, label: str) -> None:
    """Runs per minute on the scheduler at ``address``: null runner, then real tiny.yaml runs
    (caches warmed first by one run of each cache group, untimed)."""
    from distributed import Client

    from mrsim.experiments.executor import run_sweep
    from mrsim.experiments.sweep import load_sweep, plan_sweep

    with Client(address, set_as_default=False, timeout="10s") as client:
        n_workers = len(client.nthreads())
    with tempfile.TemporaryDirectory(prefix="bench-dask-") as tmp:
        sweep = Path(tmp) / "sweep.yaml"
        sweep.write_text(grid_yaml(ROOT / "scenarios" / "tiny.yaml", runs))
        plan = plan_sweep(load_sweep(sweep))
        t0 = time.perf_counter()
        report = run_sweep(plan, Path(tmp) / "null", scheduler=address, runner=null_runner,
                           progress=io.StringIO())
        null_s = time.perf_counter() - t0
        warm_caches(scheduler=address)
        t0 = time.perf_counter()
        real = run_sweep(plan, Path(tmp) / "real", scheduler=address, progress=io.StringIO())
        real_s = time.perf_counter() - t0
    load = os.getloadavg()[0]
    print(f"{label}: {n_workers} worker(s): tiny.yaml {real.total} runs in {real_s:.1f} s = "
          f"{real.total / real_s * 60:.1f} runs/min ({len(real.failed)} failed); null runner "
          f"{report.total} runs in {null_s:.1f} s ({null_s / report.total * 1000:.0f} ms per run"
          f" of Dask machinery); load average {load:.1f} on {os.cpu_count()} cores")
    for run_id, error in (real.failed + report.failed)[:3]:
        print(f"  failed {run_id}: {error}")


def dask_deployments(runs: int) -> None:
    """`dask scheduler` + `dask worker --nworkers N --nthreads 1` here, for N = 1 and 2."""
    from mrsim.experiments.deploy import LocalDeployment

    for n in (1, 2):
        with tempfile.TemporaryDirectory(prefix="bench-dask-deploy-") as tmp:
            with LocalDeployment(tmp) as dep:
                address = dep.start_scheduler(idle_timeout_s=900)
                dep.start_workers(n, 1)
                dask_throughput(address, runs, f"dask on this machine ({address})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=None,
                        help="runs per sweep (default 100; 10 with --scheduler)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--real", action="store_true", help="also run the real simulations")
    parser.add_argument("--scheduler", nargs="?", const="here", default=None, metavar="ADDRESS",
                        help="Dask throughput: on a deployment started here (no ADDRESS) or on "
                             "the scheduler at ADDRESS")
    args = parser.parse_args()
    if args.scheduler is not None:
        runs = args.runs or 10
        if args.scheduler == "here":
            dask_deployments(runs)
        else:
            from mrsim.experiments.dask_backend import check_scheduler_address

            dask_throughput(check_scheduler_address(args.scheduler), runs, args.scheduler)
        return
    runs = args.runs or 100
    if args.real:
        from mrsim.experiments.executor import scenario_runner

        warm_caches(args.workers)
        bench(runs, args.workers, scenario_runner, "tiny.yaml, real runs, warm caches",
              target_s=60.0)
    bench(runs, 1, null_runner, "machinery overhead (null runner)")
    bench(runs, args.workers, null_runner, "machinery overhead (null runner)")


if __name__ == "__main__":
    main()
