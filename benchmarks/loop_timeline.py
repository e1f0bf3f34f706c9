"""The loop timeline of runs (issue 13): when loops were found, how long after their keyframe
was made, and where each strategy's uplink bytes went.

    python benchmarks/loop_timeline.py RUN_DIR [RUN_DIR ...]

Per run (a folder with summary.json, loops.csv, keyframes.csv, messages.csv): verifications and
accepted loops (intra / inter), the delay from the query keyframe being made to its loop being
accepted (median, 90th percentile), how many loops were accepted within 5 s of their keyframe
(the ones that correct a robot's estimate while it is still there) and how long a robot went
between two of them, when each robot pair first closed a loop, the share of the uplink's rate
each robot used (wire bytes over its active time), the uplink bytes per message kind and
robot, and under two-stage how long answers took from being handed to the uplink to reaching
the server.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd


def _used(robot: dict, link) -> float | None:
    """Share of the uplink's rate the robot's wire bytes used over its active time."""
    rate = link.get("rate_bps") if isinstance(link, dict) else None
    return robot["uplink_kbps"] * 1e3 / rate if rate else None


FRESH_S = 5.0  # a loop accepted within this long of its query keyframe corrects the robot now


def timeline(run: Path) -> dict:
    summary = json.loads((run / "summary.json").read_text())
    loops = pd.read_csv(run / "loops.csv")
    kfs = pd.read_csv(run / "keyframes.csv").set_index(["robot", "kf_id"])["t_s"]
    msgs = pd.read_csv(run / "messages.csv")
    acc = loops[loops.accepted == 1]
    made = np.array([kfs.get((r, k), np.nan) for r, k in zip(acc.robot_b, acc.kf_b)])
    delay = acc.t_s.to_numpy() - made
    fresh = acc[delay < FRESH_S]
    gaps = []
    for robot in sorted(set(kfs.index.get_level_values(0))):
        t = np.sort(fresh[(fresh.robot_a == robot) | (fresh.robot_b == robot)].t_s.to_numpy())
        gaps.append(np.diff(t))
    gaps = np.concatenate(gaps) if gaps else np.array([])
    first = {}
    for row in acc.itertuples():
        if row.kind == "inter":
            pair = "-".join(sorted((row.robot_a, row.robot_b)))
            first.setdefault(pair, row.t_s)
    out = {"run": run.name, "strategy": summary.get("exchange", {}).get("strategy", "full"),
           "compression": summary.get("exchange", {}).get("compression", "none"),
           "seed": summary["seed"],
           "link": summary["link"]["spec"] if isinstance(summary["link"], dict) else summary["link"],
           "ate_final_m": summary["ate_rmse_m_joint"],
           "ate_online_m": summary["ate_rmse_m_joint_online"],
           "verified": len(loops), "accepted": len(acc),
           "accepted_intra": int((acc.kind == "intra").sum()),
           "accepted_inter": int((acc.kind == "inter").sum()),
           "delay_median_s": float(np.nanmedian(delay)) if len(delay) else None,
           "delay_p90_s": float(np.nanpercentile(delay, 90)) if len(delay) else None,
           "fresh": len(fresh),
           "fresh_gap_median_s": float(np.median(gaps)) if len(gaps) else None,
           "fresh_gap_p90_s": float(np.percentile(gaps, 90)) if len(gaps) else None,
           "first_inter_s": first,
           "bytes_by_kind": {r["name"]: r["bytes_by_kind"] for r in summary["robots"]},
           "uplink_used": {r["name"]: _used(r, summary["link"]) for r in summary["robots"]}}
    if (msgs.kind == "request").any():
        ans = msgs[(msgs.kind == "keyframe") & (msgs.outcome == "delivered")]
        wire = (ans.t_delivered_s - ans.t_sent_s).to_numpy()
        out["answers"] = len(ans)
        out["answer_wire_median_s"] = float(np.median(wire)) if len(wire) else None
        out["exchange"] = summary.get("exchange", {})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    args = ap.parse_args(argv)
    for run in args.runs:
        t = timeline(run)
        print(f"{t['run']}: {t['strategy']} / {t['compression']}, {t['link']}, seed {t['seed']}: "
              f"ATE final {t['ate_final_m']:.3f} m, online {t['ate_online_m']:.3f} m")
        print(f"  {t['verified']} verifications, {t['accepted']} loops accepted "
              f"({t['accepted_intra']} intra, {t['accepted_inter']} inter); keyframe made -> "
              f"loop accepted: median {t['delay_median_s']:.2f} s, 90 % {t['delay_p90_s']:.2f} s")
        print(f"  {t['fresh']} loops accepted within {FRESH_S:.0f} s of their keyframe; per "
              f"robot, time between two of those: median {t['fresh_gap_median_s']:.1f} s, "
              f"90 % {t['fresh_gap_p90_s']:.1f} s")
        print("  first inter-robot loop per pair: " + ", ".join(
            f"{p} {s:.1f} s" for p, s in sorted(t["first_inter_s"].items())))
        for name, kinds in t["bytes_by_kind"].items():
            used = t["uplink_used"][name]
            share = f"uplink {100 * used:.0f} % used" if used is not None else "uplink unlimited"
            print(f"  {name}: {share}; " +
                  ", ".join(f"{k} {v / 1e3:,.0f} kB" for k, v in kinds.items() if v))
        if "answers" in t:
            ex = t["exchange"]
            print(f"  two-stage: {t['answers']} answers, handed to the link -> delivered median "
                  f"{t['answer_wire_median_s']:.2f} s; " + ", ".join(
                      f"{k} {v}" for k, v in ex.items() if k not in ("strategy", "compression")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
