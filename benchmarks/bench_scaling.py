"""How a warm run's cost grows with the team: 1, 3, 10 and 30 robots (issue 15, item 4).

    python benchmarks/bench_scaling.py [--descriptor brief256] [--link unlimited]
                                       [--scenarios scenarios/mh1.yaml scenarios/mh123.yaml ...]
                                       [--out DIR] [--set server.bow_shortlist_postings=N]

Each scenario runs once as a fresh `mrsim run` subprocess (warm: run it once before to fill
the cache; a cold cache measures extraction instead). Prints one row per scenario: robots, wall
time, CPU time (the run and its waited-for workers), peak RSS of that run (its largest process),
simulated data (the sum of the robots' durations), wall milliseconds per robot-second of data
and that ratio against the 3-robot row, keyframes the server put in its database (keyframes
delivered), verifications (rows of loops.csv), loops accepted, the joint ATE and the server's
lag (median over verifications of their time minus the query keyframe's capture: link delivery
plus the server's queue; seconds of lag mean the modelled server cannot keep up). ``--cost cpu``
takes the cost per robot-second from CPU time instead of wall time (for a run that shares the
machine with others).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_SCENARIOS = ("scenarios/mh1.yaml", "scenarios/mh123.yaml", "scenarios/mh12345x2.yaml",
                     "scenarios/mh12345x6.yaml")


def timed_run(scenario: str, link: str, out: Path, descriptor: str,
              sets: tuple[str, ...] = ()) -> tuple[float, float, float]:
    """One `mrsim run` subprocess: (wall s, CPU s, peak RSS MB of its largest process)."""
    cmd = [sys.executable, "-m", "mrsim", "run", scenario, "--link", link, "--out", str(out),
           "--descriptor", descriptor, "--quiet"]
    for kv in sets:
        cmd += ["--set", kv]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    _, status, usage = os.wait4(proc.pid, 0)  # this run's rusage (its waited-for workers too)
    wall_s = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status):
        raise subprocess.CalledProcessError(os.waitstatus_to_exitcode(status), cmd)
    return wall_s, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def row_of(wall_s: float, cpu_s: float, peak_mb: float, out: Path, cost: str) -> dict:
    summary = json.loads((out / "summary.json").read_text())
    robots = summary["robots"]
    data_s = sum(r["duration_s"] for r in robots)
    with open(out / "loops.csv") as f:
        loops = list(csv.DictReader(f))
    verifications = len(loops)
    with open(out / "keyframes.csv") as f:
        t_kf = {(k["robot"], k["kf_id"]): float(k["t_s"]) for k in csv.DictReader(f)}
    # how far behind the server ran: a verification's time minus its query keyframe's capture
    # (link delivery plus the server's queue; large when the modelled server is overloaded)
    lags = sorted(float(lp["t_s"]) - t_kf[(lp["robot_b"], lp["kf_b"])] for lp in loops)
    return {
        "robots": len(robots), "wall_s": wall_s, "cpu_s": cpu_s, "peak_mb": peak_mb,
        "data_s": data_s, "cost": (wall_s if cost == "wall" else cpu_s) / data_s, "keyframes_db": sum(r["keyframes_delivered"] for r in robots),
        "verifications": verifications, "loops": summary["loops_accepted"],
        "lag_s": lags[len(lags) // 2] if lags else float("nan"),
        "ate_m": summary["ate_rmse_m_joint"],
    }


def table(rows: list[dict], cost: str = "wall") -> str:
    ref = next((r["cost"] for r in rows if r["robots"] == 3), rows[0]["cost"])
    unit = "ms/robot-s" if cost == "wall" else "cpu ms/r-s"
    head = (f"{'robots':>6} {'wall s':>8} {'CPU s':>8} {'peak MB':>8} {'data s':>8} {unit:>10} "
            f"{'vs 3':>5} {'kf in db':>8} {'verif.':>7} {'loops':>6} {'ATE m':>6} {'lag s':>6}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['robots']:>6} {r['wall_s']:8.1f} {r['cpu_s']:8.1f} {r['peak_mb']:8.0f} {r['data_s']:8.0f} "
                     f"{1000 * r['cost']:10.1f} {r['cost'] / ref:5.2f} {r['keyframes_db']:8d} "
                     f"{r['verifications']:7d} {r['loops']:6d} {r['ate_m']:6.3f} {r['lag_s']:6.2f}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=list(DEFAULT_SCENARIOS))
    ap.add_argument("--descriptor", default="brief256")
    ap.add_argument("--link", default="unlimited")
    ap.add_argument("--out", type=Path, help="keep the runs here (default: a temporary folder)")
    ap.add_argument("--cost", choices=("wall", "cpu"), default="wall",
                    help="cost per robot-second from wall time (default) or CPU time")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override for every run (e.g. "
                         "server.bow_shortlist_postings=30000); repeatable")
    a = ap.parse_args()
    root = a.out or Path(tempfile.mkdtemp(prefix="mrsim-scaling-"))
    rows = []
    for scenario in a.scenarios:
        out = root / Path(scenario).stem
        wall_s, cpu_s, peak_mb = timed_run(scenario, a.link, out, a.descriptor, tuple(a.sets))
        rows.append(row_of(wall_s, cpu_s, peak_mb, out, a.cost))
        print(f"{scenario}: {wall_s:.1f} s wall, {cpu_s:.1f} s CPU, {peak_mb:.0f} MB",
              file=sys.stderr, flush=True)
    load = os.getloadavg()[0]
    sets = f", --set {' '.join(a.sets)}" if a.sets else ""
    print(f"warm runs, {a.descriptor}, link {a.link}{sets}, cost from {a.cost} time; load average "
          f"{load:.1f} on {os.cpu_count()} cores; runs in {root}")
    print(table(rows, a.cost))


if __name__ == "__main__":
    main()
