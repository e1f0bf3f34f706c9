"""Issue 18's study: one row per run of an architecture sweep, and the figure.

    python experiments/architecture_table.py SWEEP_DIR [OUT_DIR]

Reads every ``runs/*/summary.json`` (and ``run.json`` for the sweep's label), prints a table
(markdown: mean +- sample std over seeds per point) and writes ``architecture.csv`` (one row per
run), ``architecture_points.csv`` (per point) and ``architecture.png`` (joint final ATE and
online ATE against the team's bytes sent, per descriptor, error bars over seeds) into OUT_DIR
(default SWEEP_DIR).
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


MEASURES = ("ate_joint_final_m", "ate_joint_online_m", "team_ate_worst_robot_m", "loops_accepted",
            "bytes_sent_MB", "loop_latency_all_median_s")


def by_point(table):
    """Mean and sample std over seeds of each (descriptor, label): one row per point."""
    g = table.groupby(["descriptor", "architecture", "label"])
    out = g[list(MEASURES)].agg(["mean", "std"])
    out.columns = [f"{m}_{stat}" for m, stat in out.columns]
    out["seeds"] = g["seed"].nunique()
    return out.reset_index()


def _spread_labels(ax, xs, ys, texts, min_gap_px: float = 9.0) -> None:
    """Annotate points so that no two labels overlap vertically: labels are placed right of
    their points in y order and pushed apart by at least ``min_gap_px`` (display pixels), with a
    thin leader line where a label had to move."""
    fig = ax.figure
    fig.canvas.draw()
    to_px = ax.transData.transform
    pts = [to_px((x, y)) for x, y in zip(xs, ys)]
    order = sorted(range(len(pts)), key=lambda i: pts[i][1])
    placed: list[tuple[float, float]] = []  # (x px, y px) of labels placed so far
    for i in order:
        x_px, y_px = pts[i]
        y_lab = y_px
        for px, py in placed:  # labels whose x spans may collide: keep them apart
            if abs(px - x_px) < 90 and y_lab - py < min_gap_px:
                y_lab = py + min_gap_px
        placed.append((x_px, y_lab))
        dy_pt = (y_lab - y_px) * 72.0 / fig.dpi
        ax.annotate(texts[i], (xs[i], ys[i]), xytext=(4, dy_pt + 2), textcoords="offset points",
                    fontsize=6.5, arrowprops=None if dy_pt < 1 else
                    {"arrowstyle": "-", "lw": 0.4, "color": "0.5"})


def main(argv: list[str]) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    import pandas as pd

    sweep_dir = Path(argv[0])
    out_dir = Path(argv[1]) if len(argv) > 1 else sweep_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame(rows(sweep_dir)).sort_values(["descriptor", "architecture", "label", "seed"])
    table.to_csv(out_dir / "architecture.csv", index=False)
    points = by_point(table)
    points.to_csv(out_dir / "architecture_points.csv", index=False)
    cols = ["descriptor", "architecture", "label", "seeds"]
    print("| " + " | ".join(cols + list(MEASURES)) + " |")
    print("|" + "---|" * (len(cols) + len(MEASURES)))
    for _, r in points.iterrows():
        cells = [str(r[c]) for c in cols]
        for m in MEASURES:
            mean, std = r[f"{m}_mean"], r[f"{m}_std"]
            cells.append("-" if pd.isna(mean) else
                         f"{mean:.3f}" + ("" if pd.isna(std) else f" +- {std:.3f}"))
        print("| " + " | ".join(cells) + " |")
    descs = sorted(points["descriptor"].unique())
    fig, axes = plt.subplots(1, len(descs), figsize=(6.2 * len(descs), 4.8), squeeze=False)
    for ax, d in zip(axes[0], descs):
        t = points[points["descriptor"] == d]
        caps = 2 if int(t["seeds"].max()) > 1 else 0  # no error bars to draw for one seed
        for arch, marker, colour in (("centralised", "s", "tab:blue"),
                                     ("decentralised", "o", "tab:orange")):
            g = t[t["architecture"] == arch]
            x, xe = g["bytes_sent_MB_mean"], g["bytes_sent_MB_std"].fillna(0)
            for col, face, lab in (("ate_joint_final_m", colour, "final (merged)"),
                                   ("ate_joint_online_m", "none", "online")):
                ax.errorbar(x, g[f"{col}_mean"], yerr=g[f"{col}_std"].fillna(0), xerr=xe,
                            fmt=marker, ms=6, mfc=face, mec=colour if face != "none" else "0.35",
                            ecolor="0.6", elinewidth=0.7, capsize=caps, label=f"{arch}: {lab}")
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.set_xlabel("bytes the team sent (MB, log)")
        ax.set_ylabel("joint ATE (m)")
        seeds = int(t["seeds"].max())
        ax.set_title(f"mh123, {d}: mean +- std over {seeds} seed{'s' if seeds > 1 else ''}",
                     fontsize=10)
        ax.set_ylim(bottom=0)
        _spread_labels(ax, list(t["bytes_sent_MB_mean"]), list(t["ate_joint_final_m_mean"]),
                       list(t["label"]))
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(out_dir / "architecture.png", dpi=110)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
