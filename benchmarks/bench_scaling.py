"""How a warm run's cost grows with the team: 1, 3, 10 and 30 robots (issue 15, item 4).

    python benchmarks/bench_scaling.py [--descriptor brief256] [--link unlimited]
                                       [--scenarios scenarios/mh1.yaml scenarios/mh123.yaml ...]
                                       [--out DIR]

Each scenario runs once as a fresh `mrsim run` subprocess (warm: run it once before to fill
the cache; a cold cache measures extraction instead). Prints one row per scenario: robots, wall
time, peak RSS of that run, simulated data (the sum of the robots' durations), wall seconds per
robot-second of data and that ratio against the 3-robot row, keyframes the server put in its
database (keyframes delivered), verifications (rows of loops.csv) and loops accepted.
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_run import one_run  # noqa: E402

DEFAULT_SCENARIOS = ("scenarios/mh1.yaml", "scenarios/mh123.yaml", "scenarios/mh12345x2.yaml",
                     "scenarios/mh12345x6.yaml")


def row_of(wall_s: float, peak_mb: float, summary: dict, out: Path) -> dict:
    robots = summary["robots"]
    data_s = sum(r["duration_s"] for r in robots)
    with open(out / "loops.csv") as f:
        verifications = sum(1 for _ in csv.DictReader(f))
    return {
        "robots": len(robots), "wall_s": wall_s, "peak_mb": peak_mb, "data_s": data_s,
        "cost": wall_s / data_s, "keyframes_db": sum(r["keyframes_delivered"] for r in robots),
        "verifications": verifications, "loops": summary["loops_accepted"],
        "ate_m": summary["ate_rmse_m_joint"],
    }


def table(rows: list[dict]) -> str:
    ref = next((r["cost"] for r in rows if r["robots"] == 3), rows[0]["cost"])
    head = (f"{'robots':>6} {'wall s':>8} {'peak MB':>8} {'data s':>8} {'ms/robot-s':>10} "
            f"{'vs 3':>5} {'kf in db':>8} {'verif.':>7} {'loops':>6} {'ATE m':>6}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['robots']:>6} {r['wall_s']:8.1f} {r['peak_mb']:8.0f} {r['data_s']:8.0f} "
                     f"{1000 * r['cost']:10.1f} {r['cost'] / ref:5.2f} {r['keyframes_db']:8d} "
                     f"{r['verifications']:7d} {r['loops']:6d} {r['ate_m']:6.3f}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=list(DEFAULT_SCENARIOS))
    ap.add_argument("--descriptor", default="brief256")
    ap.add_argument("--link", default="unlimited")
    ap.add_argument("--out", type=Path, help="keep the runs here (default: a temporary folder)")
    a = ap.parse_args()
    root = a.out or Path(tempfile.mkdtemp(prefix="mrsim-scaling-"))
    import os

    rows = []
    for scenario in a.scenarios:
        out = root / Path(scenario).stem
        wall, peak_mb, summary = one_run(scenario, a.link, str(out), dict(os.environ),
                                         a.descriptor)
        rows.append(row_of(wall, peak_mb, summary, out))
        print(f"{scenario}: {wall:.1f} s wall", file=sys.stderr, flush=True)
    print(f"warm runs, {a.descriptor}, link {a.link}; runs in {root}")
    print(table(rows))


if __name__ == "__main__":
    main()
