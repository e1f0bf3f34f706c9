"""Loop verification by PoseLib against OpenCV's RANSAC on the same runs (issue 15).

    python experiments/pnp_table.py POSELIB_DIR experiments/results/bandwidth [--rate 7]

POSELIB_DIR is a sweep of experiments/pnp_methods.yaml; the second directory holds the bandwidth
study, whose rows are the RANSAC twins (same scenario, descriptor, link, rate and seed). Runs are
paired on (descriptor, link, seed); a pair missing on either side is left out and counted. Prints,
per descriptor and link: final and online merged-map ATE (cm, mean +- sample std over the seeds),
loops accepted, false loops (summed), RANSAC then PoseLib; then the totals and the mean paired
differences. No times: the two sweeps ran on other days and loads (benchmarks/bench_run.py times
the estimators back to back).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bandwidth_table import _rate_bps, per_run  # noqa: E402

KEY = ["descriptor", "link", "seed"]


def paired(poselib: pd.DataFrame, ransac: pd.DataFrame, rate: float) -> pd.DataFrame:
    """One row per (descriptor, link, seed) found in both: each side's figures, suffixed."""
    sides = []
    for df, tag in ((ransac, "ransac"), (poselib, "poselib")):
        runs = per_run(df)
        runs["loops"] = df["loops_accepted"].to_numpy()
        runs = runs[runs["keyframe_rate"] == rate]
        cols = ["final_cm", "online_cm", "loops", "loops_false"]
        sides.append(runs[KEY + cols].set_index(KEY).add_suffix(f"_{tag}"))
    return sides[0].join(sides[1], how="inner").reset_index()


def _pm(s: pd.Series) -> str:
    return f"{s.mean():.1f} ± {s.std(ddof=1):.1f}" if len(s) > 1 else f"{s.mean():.1f}"


def table(pairs: pd.DataFrame) -> str:
    lines = ["| descriptor | link | runs | final ATE cm (RANSAC / PoseLib) | online ATE cm | "
             "loops | false loops |", "|---" * 7 + "|"]
    mean = lambda s: f"{s.mean():.0f}"  # noqa: E731
    total = lambda s: f"{int(s.sum())}"  # noqa: E731
    for d in dict.fromkeys(pairs["descriptor"]):
        one = pairs[pairs["descriptor"] == d]
        for link in sorted(one["link"].unique(), key=_rate_bps):
            g = one[one["link"] == link]
            cells = [f"{f(g[col + '_ransac'])} / {f(g[col + '_poselib'])}"
                     for col, f in (("final_cm", _pm), ("online_cm", _pm), ("loops", mean),
                                    ("loops_false", total))]
            lines.append(f"| {d} | {link} | {len(g)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("poselib_dir", type=Path)
    ap.add_argument("ransac_dir", type=Path)
    ap.add_argument("--rate", type=float, default=7, help="keyframe rate of the pairs (Hz)")
    a = ap.parse_args()
    poselib = pd.read_csv(a.poselib_dir / "results.csv")
    pairs = paired(poselib, pd.read_csv(a.ransac_dir / "results.csv"), a.rate)
    print(f"{len(pairs)} pairs of runs ({len(poselib) - len(pairs)} PoseLib runs without a twin)\n")
    print(table(pairs))
    diff = {c: pairs[f"{c}_poselib"] - pairs[f"{c}_ransac"]
            for c in ("final_cm", "online_cm", "loops")}
    print("\nPoseLib minus RANSAC, mean over the pairs (sample std): "
          + ", ".join(f"{c} {v.mean():+.2f} ({v.std(ddof=1):.2f})" for c, v in diff.items()))
    print(f"False loops accepted: RANSAC {int(pairs.loops_false_ransac.sum())} in "
          f"{int((pairs.loops_false_ransac > 0).sum())} runs, PoseLib "
          f"{int(pairs.loops_false_poselib.sum())} in {int((pairs.loops_false_poselib > 0).sum())}")


if __name__ == "__main__":
    main()
