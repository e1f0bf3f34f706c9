"""The bandwidth study's README tables from its results.csv (experiments/results/bandwidth).

    python experiments/bandwidth_table.py experiments/results/bandwidth [--rate 7]

Prints, at one keyframe rate, per uplink capacity (rows) and descriptor (columns): the final
merged-map ATE in cm as mean +- sample std over the seeds, then the mean online ATE; and the
share of keyframes delivered with the uplink rate actually used per robot (kbit/s, mean over
robots and seeds). Then the bytes each descriptor sends at every rate on an unlimited link, and
the study's odometry-only ATE and false loops.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def _rate_bps(link: str) -> float:
    """Sort key of a link spec: '64kbps' -> 64e3, 'unlimited' -> inf."""
    from netmodels import parse_link

    rate = parse_link(str(link)).rate_bps
    return float("inf") if rate is None else float(rate)


def _robots(df: pd.DataFrame) -> list[str]:
    return sorted({c.split(".")[0] for c in df.columns if c.endswith(".keyframes_delivered")})


def per_run(df: pd.DataFrame) -> pd.DataFrame:
    """One row per run: axes, final / online ATE (cm), delivered share, mean uplink kbit/s."""
    robots = _robots(df)
    out = df[["descriptor", "link", "keyframe_rate", "seed"]].copy()
    out["final_cm"] = 100 * df["ate_rmse_m_joint"]
    out["online_cm"] = 100 * df["ate_rmse_m_joint_online"]
    out["odom_cm"] = 100 * df["ate_rmse_m_joint_odom"]
    out["delivered"] = (sum(df[f"{r}.keyframes_delivered"] for r in robots)
                        / sum(df[f"{r}.keyframes"] for r in robots))
    out["kbps"] = sum(df[f"{r}.uplink_kbps"] for r in robots) / len(robots)
    out["loops_false"] = df["loops_false"]
    return out


def _grid(runs: pd.DataFrame, descriptors: list[str], cell) -> str:
    links = sorted(runs["link"].unique(), key=_rate_bps)
    lines = ["| uplink per robot | " + " | ".join(descriptors) + " |",
             "|---" * (len(descriptors) + 1) + "|"]
    for link in links:
        row = [cell(runs[(runs["link"] == link) & (runs["descriptor"] == d)]) for d in descriptors]
        lines.append(f"| {link} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("results_dir", type=Path)
    ap.add_argument("--rate", type=float, default=7, help="keyframe rate of the tables (Hz)")
    a = ap.parse_args()
    runs = per_run(pd.read_csv(a.results_dir / "results.csv"))
    descriptors = list(dict.fromkeys(runs["descriptor"]))
    at = runs[runs["keyframe_rate"] == a.rate]
    print(f"{len(runs)} runs; tables at {a.rate:g} Hz keyframes ({len(at)} runs)\n")
    print("Final / online merged-map ATE (cm): mean +- sample std of the final, then mean online\n")
    print(_grid(at, descriptors, lambda g: (f"{g.final_cm.mean():.1f} ± {g.final_cm.std(ddof=1):.1f}"
                                            f" / {g.online_cm.mean():.1f}") if len(g) else "—"))
    print("\nKeyframes delivered / uplink kbit/s used per robot\n")
    print(_grid(at, descriptors, lambda g: (f"{100 * g.delivered.mean():.0f} % / "
                                            f"{g.kbps.mean():,.0f}") if len(g) else "—"))
    free = runs[runs["link"] == "unlimited"]
    print("\nUplink kbit/s per robot on an unlimited link, by keyframe rate:")
    for d in descriptors:
        by_rate = free[free["descriptor"] == d].groupby("keyframe_rate")["kbps"].mean()
        print(f"  {d}: " + ", ".join(f"{r:g} Hz {v:,.0f}" for r, v in by_rate.items()))
    bad = runs[runs["loops_false"] > 0]
    print(f"\nOdometry alone: {runs.odom_cm.mean():.1f} cm mean ({runs.odom_cm.min():.1f}-"
          f"{runs.odom_cm.max():.1f}); false loops accepted: {int(runs.loops_false.sum())} in "
          f"{len(bad)} of {len(runs)} runs")


if __name__ == "__main__":
    main()
