"""``mrsim sweep SWEEP.yaml --out DIR``: run a parameter study (resumable, parallel, Dask)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "sweep", help="run a sweep of scenarios (grid of descriptors, links, rates, seeds)",
        description="Run every run of a sweep definition into DIR. Finished runs are kept and "
                    "skipped when the same command runs again; DIR/results.csv has one row per "
                    "finished run. Exit status 1 if any run failed.",
    )
    parser.add_argument("sweep", type=Path, metavar="SWEEP.yaml", help="sweep definition")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="results folder")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="local worker processes (default: the number of cores)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on a Dask distributed cluster, e.g. tcp://10.0.0.5:8786 "
                             "(schemes: tcp, tls, ucx, ws, wss, inproc); every worker needs "
                             "the same mrsim code, data and weights (experiments/README.md)")
    parser.add_argument("--scheduler-wait", type=float, default=60.0, metavar="SECONDS",
                        help="with --scheduler: how long to wait for a lost scheduler to come "
                             "back with workers before stopping (default 60; the finished runs "
                             "are kept and the same command finishes the rest)")
    parser.add_argument("--force", action="store_true",
                        help="use DIR even if it holds a different sweep (its finished runs "
                             "that this sweep also has are reused)")
    parser.add_argument("--dry-run", action="store_true",
                        help="list the runs and which are finished; run nothing")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bar or progress lines (the closing summary and the "
                             "failures are still printed)")
    parser.set_defaults(func=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    from mrsim.errors import ConfigError
    from mrsim.experiments.sweep import load_sweep, plan_sweep

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: {args.workers} must be at least 1")
    if args.scheduler is not None:
        from mrsim.experiments.dask_backend import check_scheduler_address

        check_scheduler_address(args.scheduler)
    if not args.scheduler_wait > 0:
        raise ConfigError(f"--scheduler-wait: {args.scheduler_wait:g} must be a positive number "
                          "of seconds")
    plan = plan_sweep(load_sweep(args.sweep))
    if plan.duplicates:
        print(f"sweep: {plan.duplicates} points resolve to a configuration already in the sweep; "
              "each configuration runs once", file=sys.stderr)
    if args.dry_run:
        return _dry_run(plan, args.out)
    from mrsim.experiments.executor import run_sweep

    import contextlib
    import os

    # --quiet: the progress lines go nowhere (None: stderr)
    with open(os.devnull, "w") if args.quiet else contextlib.nullcontext() as lines:
        report = run_sweep(plan, args.out, workers=args.workers, scheduler=args.scheduler,
                           force=args.force, scheduler_wait_s=args.scheduler_wait,
                           progress=lines)
    again = f" ({report.stale} of them again: assets changed)" if report.stale else ""
    print(f"sweep {plan.spec.name}: {report.total} runs — {report.finished} finished now{again}, "
          f"{report.skipped} already finished, {len(report.failed)} failed "
          f"({report.wall_s:.1f} s); results: {report.results[0]}")
    for run_id, error in report.failed[:10]:
        print(f"  failed {run_id}: {error}  (see {args.out / 'runs' / run_id / 'error.txt'})")
    if len(report.failed) > 10:
        print(f"  ... and {len(report.failed) - 10} more")
    return 0 if report.ok else 1


def _dry_run(plan, out: Path) -> int:
    from mrsim.experiments.executor import assets_by_descriptor, scenario_assets
    from mrsim.experiments.store import RunStore

    store = RunStore(out)
    assets_of = assets_by_descriptor(scenario_assets)
    done = 0
    for run in plan.runs:
        finished = store.is_finished(run.run_id, assets_of(run.scenario))
        done += finished
        state = "done" if finished else ("stale" if store.is_finished(run.run_id) else "todo")
        print(f"{state:<5} {run.run_id} {run.point.describe()}")
    print(f"sweep {plan.spec.name}: {len(plan.runs)} runs, {done} finished in {out}")
    return 0
