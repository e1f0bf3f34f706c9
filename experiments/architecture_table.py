"""Issue 18's study: one row per run of an architecture sweep, and the figure.

    python experiments/architecture_table.py SWEEP_DIR [OUT_DIR]

Reads every ``runs/*/summary.json`` (and ``run.json`` for the sweep's label), prints a table
(markdown) and writes ``architecture.csv`` and ``architecture.png`` (joint final ATE and online
ATE against the team's bytes sent, per descriptor) into OUT_DIR (default SWEEP_DIR).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def rows(sweep_dir: Path) -> list[dict]:
    out = []
    for p in sorted(sweep_dir.glob("runs/*/summary.json")):
        s = json.loads(p.read_text())
        run = json.loads((p.parent / "run.json").read_text()) if (p.parent / "run.json").exists() else {}
        label = run.get("label") or (run.get("point") or {}).get("label") or p.parent.name
        dec = s.get("decentral")
        robots = s["robots"]
        if dec is None:
            sent = sum(r["uplink_bytes"] + r["downlink_bytes"] for r in robots)
            team = None
        else:
            sent = sum(r["decentral"]["bytes_sent"] for r in robots)
            team = max(r["decentral"].get("team_ate_m") or 0.0 for r in robots)
        out.append({
            "label": label, "descriptor": s["descriptor"], "seed": s["seed"],
            "architecture": s.get("architecture", "centralised"),
            "ate_joint_final_m": s["ate_rmse_m_joint"],
            "ate_joint_online_m": s["ate_rmse_m_joint_online"],
            "team_ate_worst_robot_m": team,
            "loops_accepted": s["loops_accepted"], "loops_false": s["loops_false"],
            "bytes_sent_MB": sent / 1e6,
            "loops_known_by_all": None if dec is None else dec["loops_known_by_all"],
            "loops_shared": None if dec is None else dec["loops_shared"],
            "loop_latency_all_median_s": None if dec is None else dec["loop_latency_all_s"]["median"],
            "component_changes": None if dec is None else dec["component_changes"],
            "relayed_kB": None if dec is None else sum(r["decentral"]["bytes_relayed"] for r in robots) / 1e3,
            "wall_s": s["wall_s"],
        })
    return out


def _fmt(v) -> str:
    if v is None:
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def main(argv: list[str]) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    import pandas as pd

    sweep_dir = Path(argv[0])
    out_dir = Path(argv[1]) if len(argv) > 1 else sweep_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame(rows(sweep_dir)).sort_values(["descriptor", "architecture", "label"])
    table.to_csv(out_dir / "architecture.csv", index=False)
    cols = list(table.columns)
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for _, r in table.iterrows():
        print("| " + " | ".join(_fmt(r[c]) for c in cols) + " |")
    descs = sorted(table["descriptor"].unique())
    fig, axes = plt.subplots(1, len(descs), figsize=(5.5 * len(descs), 4.4), squeeze=False)
    for ax, d in zip(axes[0], descs):
        t = table[table["descriptor"] == d]
        for arch, marker in (("centralised", "s"), ("decentralised", "o")):
            g = t[t["architecture"] == arch]
            ax.scatter(g["bytes_sent_MB"], g["ate_joint_final_m"], marker=marker, s=40,
                       label=f"{arch}: final (merged)")
            ax.scatter(g["bytes_sent_MB"], g["ate_joint_online_m"], marker=marker, s=40,
                       facecolors="none", edgecolors="0.3", label=f"{arch}: online")
            for _, r in g.iterrows():
                ax.annotate(r["label"], (r["bytes_sent_MB"], r["ate_joint_final_m"]),
                            fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.set_xlabel("bytes the team sent (MB, log)")
        ax.set_ylabel("joint ATE (m)")
        ax.set_title(f"mh123, {d}, seed {int(t['seed'].iloc[0])}", fontsize=10)
        ax.set_ylim(bottom=0)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(out_dir / "architecture.png", dpi=110)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
