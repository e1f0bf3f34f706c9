"""Wall time and peak memory of `mrsim run` on a scenario, cold (empty cache) and warm.

    python benchmarks/bench_run.py scenarios/mh123.yaml [--link 128kbps] [--descriptor brief256]
                                   [--cold] [--runs 2] [--set server.pnp_method=ransac]

Each run is a fresh subprocess (so peak RSS is that run's own); --cold points MRSIM_CACHE at an
empty temporary folder for the first run, the following runs are warm, and prints what the cold
run left in that cache (bytes per namespace: features, synth-frames, synth-world, ...).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time


def one_run(scenario: str, link: str, out: str, env: dict,
            descriptor: str | None = None, sets: tuple[str, ...] = ()) -> tuple[float, float, dict]:
    """One `mrsim run` subprocess: (wall s, its own peak RSS MB, summary.json)."""
    cmd = [sys.executable, "-m", "mrsim", "run", scenario, "--link", link, "--out", out, "--quiet"]
    if descriptor:
        cmd += ["--descriptor", descriptor]
    for kv in sets:
        cmd += ["--set", kv]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env)
    _, status, usage = os.wait4(proc.pid, 0)  # this run's rusage (its waited-for workers too)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise subprocess.CalledProcessError(proc.returncode, cmd)
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    return wall, usage.ru_maxrss / 1024, summary


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario")
    ap.add_argument("--link", default="unlimited")
    ap.add_argument("--descriptor", help="override the scenario's descriptor")
    ap.add_argument("--cold", action="store_true", help="start from an empty cache")
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override passed on to `mrsim run` (repeatable)")
    a = ap.parse_args()
    env = dict(os.environ)
    tmp = tempfile.mkdtemp(prefix="mrsim-bench-")
    if a.cold:
        env["MRSIM_CACHE"] = os.path.join(tmp, "cache")
    for i in range(a.runs):
        kind = "cold" if (a.cold and i == 0) else "warm"
        wall, peak_mb, s = one_run(a.scenario, a.link, os.path.join(tmp, f"run{i}"), env, a.descriptor,
                                   tuple(a.sets))
        cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
        print(f"{kind:4s} run {i}: CPU of all runs so far {cpu.ru_utime + cpu.ru_stime:6.1f} s, wall {wall:6.1f} s (in-run wall_s {s['wall_s']:.1f} s), "
              f"peak RSS {peak_mb:7.0f} MB, loops {s['loops_accepted']}, joint ATE "
              f"{s['ate_rmse_m_joint']:.3f} m (odometry {s['ate_rmse_m_joint_odom']:.3f} m)")
        if kind == "cold":
            print(f"cache after the cold run: {cache_footprint(env['MRSIM_CACHE'])}")


if __name__ == "__main__":
    main()
