"""Issue 13's targets, from a finished (or partly finished) strategies sweep.

    python benchmarks/strategy_targets.py RESULTS_DIR [--link 128kbps] [--figure FILE.png]
                                          [--markdown]

Reads every ``RESULTS_DIR/runs/*/summary.json`` (with its ``scenario.json``) and prints

1. per descriptor, at ``--link``: the online joint ATE of ``two-stage`` over that of ``full``
   (compression none, mean over the seeds present). Target: <= 0.9.
2. per descriptor: bytes per full keyframe message with ``lossless`` over ``none`` (strategy
   full, every link present pooled). Target: >= 20 % fewer.
3. a table: strategy x compression x link -> final / online joint ATE, uplink bytes per robot,
   bits per feature, keyframes delivered (means over seeds, with the number of runs).
4. with ``--markdown``: per descriptor, a README table, link x strategy -> for each compression
   the final joint ATE (mean +- sample std over the seeds) / the mean online ATE in cm, then MB
   sent per robot and loops accepted for each compression.

and writes a Pareto figure (final and online joint ATE against uplink bytes sent per robot,
one row of panels per descriptor, one marker per run, one colour per strategy, one marker per
compression).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np


def load_runs(results: Path) -> list[dict]:
    rows = []
    for s_path in sorted((results / "runs").glob("*/summary.json")):
        s = json.loads(s_path.read_text())
        sc = json.loads((s_path.parent / "scenario.json").read_text())
        ex = sc.get("exchange") or {}
        robots = s["robots"]
        kf_bytes = [r["keyframe_bytes_mean"] for r in robots if r.get("keyframe_bytes_mean")]
        bpf = [r["bits_per_feature"] for r in robots if r.get("bits_per_feature")]
        rows.append({
            "run": s_path.parent.name, "descriptor": s["descriptor"],
            "strategy": ex.get("strategy", "full"), "compression": ex.get("compression", "none"),
            "link": sc["network"]["uplink"], "seed": s["seed"],
            "ate_final_m": s["ate_rmse_m_joint"], "ate_online_m": s["ate_rmse_m_joint_online"],
            "uplink_bytes_per_robot": float(np.mean([r["uplink_bytes"] for r in robots])),
            "keyframe_bytes": float(np.mean(kf_bytes)) if kf_bytes else None,
            "bits_per_feature": float(np.mean(bpf)) if bpf else None,
            "delivered": float(np.mean([r["keyframes_delivered"] / max(r["keyframes"], 1)
                                        for r in robots])),
            "loops": s["loops_accepted"], "duration_s": s["sim_duration_s"],
        })
    return rows


def _mean(rows, key):
    vals = [r[key] for r in rows if r[key] is not None]
    return float(np.mean(vals)) if vals else None


def _select(rows, **kw):
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def target_two_stage(rows, link: str) -> list[str]:
    out = []
    for d in sorted({r["descriptor"] for r in rows}):
        full = _select(rows, descriptor=d, link=link, strategy="full", compression="none")
        two = _select(rows, descriptor=d, link=link, strategy="two-stage", compression="none")
        if not full or not two:
            out.append(f"  {d}: not measured (full {len(full)} runs, two-stage {len(two)} runs "
                       f"at {link})")
            continue
        a, b = _mean(full, "ate_online_m"), _mean(two, "ate_online_m")
        ratio = b / a
        out.append(f"  {d}: online joint ATE two-stage {b:.3f} m / full {a:.3f} m = {ratio:.2f}x "
                   f"(seeds: {sorted(r['seed'] for r in two)}) -> "
                   f"{'PASS' if ratio <= 0.9 else 'FAIL'} (target <= 0.90x)")
    return out


def target_lossless(rows) -> list[str]:
    out = []
    for d in sorted({r["descriptor"] for r in rows}):
        none = _select(rows, descriptor=d, strategy="full", compression="none")
        for comp in ("lossless", "quantised"):
            c = _select(rows, descriptor=d, strategy="full", compression=comp)
            a, b = _mean(none, "keyframe_bytes"), _mean(c, "keyframe_bytes")
            if a is None or b is None:
                out.append(f"  {d} {comp}: not measured")
                continue
            cut = 1 - b / a
            verdict = ("PASS" if cut >= 0.2 else "FAIL") if comp == "lossless" else "(no target)"
            bn, bc = _mean(none, "bits_per_feature"), _mean(c, "bits_per_feature")
            out.append(f"  {d} {comp}: {b:,.0f} B per keyframe vs none {a:,.0f} B: "
                       f"{100 * cut:.1f} % fewer; bits per feature {bc:.1f} vs {bn:.1f} -> "
                       f"{verdict}{' (target >= 20 %)' if comp == 'lossless' else ''}")
    return out


def table(rows) -> list[str]:
    keys = sorted({(r["descriptor"], r["link"], r["strategy"], r["compression"]) for r in rows})
    head = (f"  {'descriptor':10s} {'link':>10s} {'strategy':>9s} {'compr.':>9s} {'n':>2s} "
            f"{'ATE fin m':>9s} {'online m':>9s} {'kB/robot':>9s} {'bit/feat':>8s} {'deliv':>6s}")
    out = [head]
    for d, link, st, comp in keys:
        g = _select(rows, descriptor=d, link=link, strategy=st, compression=comp)

        def f(key, fmt):
            v = _mean(g, key)
            return "-" if v is None else fmt.format(v)

        out.append(f"  {d:10s} {link:>10s} {st:>9s} {comp:>9s} {len(g):2d} "
                   f"{f('ate_final_m', '{:9.3f}')} {f('ate_online_m', '{:9.3f}')} "
                   f"{_mean(g, 'uplink_bytes_per_robot') / 1000:9.0f} "
                   f"{f('bits_per_feature', '{:8.1f}')} {f('delivered', '{:6.2f}')}")
    return out


STRATEGIES = ("full", "two-stage", "adaptive")
COMPRESSIONS = ("none", "lossless", "quantised")


def _link_bps(link: str) -> float:
    """Sort key of a link spec: its rate; inf for unlimited (or a spec that does not parse here,
    e.g. one naming a rendezvous file relative to its sweep)."""
    from netmodels import parse_link
    from netmodels.errors import NetmodelsError

    try:
        rate = parse_link(link).rate_bps
    except NetmodelsError:
        return math.inf
    return math.inf if rate is None else float(rate)


def markdown(rows) -> list[str]:
    """Per descriptor: link x strategy rows, the three compressions side by side."""
    out = []
    for d in sorted({r["descriptor"] for r in rows}):
        out += [f"**{d}** (final ATE cm mean +- std / online cm; MB per robot; loops accepted)", "",
                "| link | strategy | " + " | ".join(COMPRESSIONS) + " | MB / robot ("
                + " / ".join(COMPRESSIONS) + ") | loops (" + " / ".join(COMPRESSIONS) + ") |",
                "|---" * (len(COMPRESSIONS) + 4) + "|"]
        links = sorted({r["link"] for r in rows if r["descriptor"] == d}, key=_link_bps)
        for link in links:
            for st in STRATEGIES:
                cells, mb, loops = [], [], []
                for comp in COMPRESSIONS:
                    g = _select(rows, descriptor=d, link=link, strategy=st, compression=comp)
                    if not g:
                        for column in (cells, mb, loops):
                            column.append("—")
                        continue
                    fin = 100 * np.array([r["ate_final_m"] for r in g])
                    std = f" ± {fin.std(ddof=1):.1f}" if len(g) > 1 else ""
                    cells.append(f"{fin.mean():.1f}{std} / {100 * _mean(g, 'ate_online_m'):.1f}")
                    mb.append(f"{_mean(g, 'uplink_bytes_per_robot') / 1e6:.2f}")
                    loops.append(f"{_mean(g, 'loops'):.0f}")
                if any(c != "—" for c in cells):
                    out.append(f"| {link} | {st} | " + " | ".join(cells) + f" | {' / '.join(mb)} | "
                               f"{' / '.join(loops)} |")
        out.append("")
    return out


def pareto_figure(rows, path: Path) -> None:
    """Final and online joint ATE against uplink bytes per robot, one row of panels per
    descriptor; an ATE axis is logarithmic when its values span more than 6x."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter

    colours = {"full": "#1f77b4", "two-stage": "#d6007e", "adaptive": "#2ca02c"}
    markers = {"none": "o", "lossless": "s", "quantised": "^"}
    descriptors = sorted({r["descriptor"] for r in rows})
    fig, axes = plt.subplots(len(descriptors), 2, figsize=(11, 1.0 + 3.4 * len(descriptors)),
                             squeeze=False)
    ticks = FuncFormatter(lambda v, _: f"{v:g}")
    minor = FuncFormatter(  # 2, 3, 5 of each decade only
        lambda v, _: f"{v:g}" if v > 0 and round(v / 10 ** math.floor(math.log10(v))) in
        (2, 3, 5) else "")
    for row, d in zip(axes, descriptors):
        mine = [r for r in rows if r["descriptor"] == d]
        for ax, key, title in ((row[0], "ate_final_m", "final joint ATE"),
                               (row[1], "ate_online_m", "online joint ATE")):
            for r in mine:
                ax.scatter(r["uplink_bytes_per_robot"] / 1e6, r[key], s=36,
                           color=colours.get(r["strategy"], "0.4"),
                           marker=markers.get(r["compression"], "x"), alpha=0.85,
                           edgecolor="black", linewidth=0.4)
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(ticks)
            ax.xaxis.set_minor_formatter(minor)
            values = [r[key] for r in mine if r[key] and r[key] > 0]
            if values and max(values) / min(values) > 6:
                ax.set_yscale("log")
                ax.yaxis.set_major_formatter(ticks)
                ax.yaxis.set_minor_formatter(minor)
            ax.set_xlabel("uplink bytes sent per robot (MB, log)")
            ax.set_ylabel(f"{title} (m)")
            ax.set_title(f"{d}: {title}")
            ax.grid(True, alpha=0.3)
    present = {r["strategy"] for r in rows} | {r["compression"] for r in rows}
    handles = [Line2D([], [], color=c, marker="o", linestyle="none", label=s)
               for s, c in colours.items() if s in present]
    handles += [Line2D([], [], color="0.4", marker=m, linestyle="none", label=f"compression {c}")
                for c, m in markers.items() if c in present]
    fig.legend(handles=handles, loc="lower center", ncol=6, frameon=False,
               title="one marker per run; identical runs overlap (adaptive = full where the "
                     "link never slows it)", title_fontsize=8)
    fig.tight_layout(rect=(0, 0.9 / (1.0 + 3.4 * len(descriptors)), 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--link", default="128kbps", help="the link of target 1 (default 128kbps)")
    ap.add_argument("--figure", type=Path, help="Pareto figure (default RESULTS/"
                                                "strategies_pareto.png)")
    ap.add_argument("--markdown", action="store_true", help="also print the README tables")
    args = ap.parse_args(argv)
    rows = load_runs(args.results)
    if not rows:
        print(f"{args.results}: no finished runs (runs/*/summary.json)", file=sys.stderr)
        return 1
    durations = sorted({r["duration_s"] for r in rows})
    print(f"{len(rows)} runs from {args.results} (simulated {durations[0]:.0f}-"
          f"{durations[-1]:.0f} s each)")
    print(f"Target 1: two-stage vs full at {args.link}, online joint ATE")
    print("\n".join(target_two_stage(rows, args.link)))
    print("Target 2: lossless vs none, bytes per full keyframe message (strategy full)")
    print("\n".join(target_lossless(rows)))
    print("All cells (means over seeds):")
    print("\n".join(table(rows)))
    if args.markdown:
        print("\n".join(markdown(rows)))
    fig = args.figure or args.results / "strategies_pareto.png"
    pareto_figure(rows, fig)
    print(f"wrote {fig}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
