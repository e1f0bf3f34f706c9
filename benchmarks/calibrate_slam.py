"""Calibrate the baseline, not the method: brief256 (BRIEF, as in MR-VINS / VINS-Mono) single-robot
runs on mh1, mh2, mh3 over unlimited links, in each world appearance, against the target band of
issue 11 (final ATE within 4.5-15 cm, where VINS-Mono with loop closure and the paper's MR-VINS
land: 6.15 / 5.88 / 11.58 cm on MH_01 / 02 / 03), with the loop statistics behind them.

    python benchmarks/calibrate_slam.py [--appearance easy euroc] [--scenario mh1 mh2 mh3]
        [--out DIR] [--descriptor brief256]

Runs are written under DIR/<scenario>-<appearance> (default a temporary folder) and reused when
their summary.json is already there, so the table can be printed again without re-running.
The odometry preset is the scenario's own (never changed to reach the band).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BAND_M = (0.045, 0.15)
PAPER_MR_VINS_M = {"mh1": 0.0615, "mh2": 0.0588, "mh3": 0.1158}


def run_or_reuse(scenario: str, appearance: str, descriptor: str, out: Path) -> Path:
    from mrsim.config.scenario import load_scenario
    from mrsim.runner import run_scenario

    run_dir = out / f"{scenario}-{appearance}"
    if not (run_dir / "summary.json").is_file():
        sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml",
                           {"descriptor": descriptor, "world.appearance": appearance,
                            "link": "unlimited", "downlink": "unlimited"})
        run_scenario(sc, run_dir, quiet=False)
    return run_dir


def loop_statistics(run_dir: Path) -> dict:
    """Candidates verified, accepted loops and their inliers, false loops, PCM rejections."""
    import pandas as pd

    loops = pd.read_csv(run_dir / "loops.csv")
    accepted = loops[loops["accepted"] == 1]
    reason = loops["reason"].astype(str)
    inl = accepted["inliers"].to_numpy()
    return {
        "candidates": len(loops),
        "accepted": len(accepted),
        "false_accepted": int((accepted["true_loop"] == 0).sum()),
        "pcm_rejected": int(reason.str.startswith("pose graph").sum()),  # PCM / GNC verdicts
        "too_few_matches": int(reason.str.contains("matches <").sum()),
        "too_few_inliers": int(reason.str.contains("inliers <").sum()),
        "inliers_p10_p50_p90": (tuple(int(v) for v in np.percentile(inl, [10, 50, 90]))
                                if len(inl) else None),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--appearance", nargs="+", default=["easy", "euroc"])
    ap.add_argument("--scenario", nargs="+", default=["mh1", "mh2", "mh3"])
    ap.add_argument("--descriptor", default="brief256")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    out = a.out or Path(tempfile.mkdtemp(prefix="mrsim-calibrate-slam-"))
    rows = []
    for appearance in a.appearance:
        for scenario in a.scenario:
            run_dir = run_or_reuse(scenario, appearance, a.descriptor, out)
            summary = json.loads((run_dir / "summary.json").read_text())
            robot = summary["robots"][0]
            rows.append((scenario, appearance, robot, loop_statistics(run_dir)))
    print(f"{a.descriptor}, unlimited links; target band {BAND_M[0] * 100:.1f}-{BAND_M[1] * 100:.0f}"
          f" cm final ATE; runs in {out}\n")
    print("scenario appearance  final cm  online cm  odom cm  paper MR-VINS  verdict | candidates"
          "  accepted  false  PCM-rejected  few-matches  few-inliers  accepted inliers p10/50/90")
    passed = 0
    for scenario, appearance, r, s in rows:
        ok = BAND_M[0] <= r["ate_rmse_m"] <= BAND_M[1]
        passed += ok
        paper = PAPER_MR_VINS_M.get(scenario)
        inl = "/".join(map(str, s["inliers_p10_p50_p90"])) if s["inliers_p10_p50_p90"] else "-"
        print(f"{scenario:8s} {appearance:10s} {r['ate_rmse_m'] * 100:8.2f}  "
              f"{r['ate_rmse_m_online'] * 100:9.2f}  {r['ate_rmse_m_odom'] * 100:7.2f}  "
              f"{'' if paper is None else f'{paper * 100:.2f}':>13s}  {'PASS' if ok else 'FAIL':7s} | "
              f"{s['candidates']:10d}  {s['accepted']:8d}  {s['false_accepted']:5d}  "
              f"{s['pcm_rejected']:12d}  {s['too_few_matches']:11d}  {s['too_few_inliers']:11d}  {inl}")
    print(f"\n{passed}/{len(rows)} runs inside the band")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
