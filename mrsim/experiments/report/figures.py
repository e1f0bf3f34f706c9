"""The report's still figures: trajectories with loops, link timelines, keyframe latency."""

from __future__ import annotations

import io
import math

import numpy as np

from mrsim.experiments.plots import STYLE
from mrsim.experiments.report.data import (
    RunData,
    accepted_loops,
    binned_rates,
    keyframe_latency_s,
)

LOOP_STYLES = {  # kind -> (label, colour, line width, line style)
    "intra": ("intra-robot loop", "#2ca02c", 1.0, "-"),
    "inter": ("inter-robot loop", "#d6007e", 2.4, "-"),
    "false": ("false loop (accepted, wrong place)", "#d62728", 1.6, "--"),
}


def robot_colours(robots) -> dict[str, tuple]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return {name: cmap(i % 10) for i, name in enumerate(robots)}


def png_bytes(fig, dpi: int = 110) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def trajectory_figure(data: RunData):
    """Top view: odometry alone (left); final estimate with accepted loops (right)."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    if not data.trajectories:
        return None
    colour = robot_colours(data.robots)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(11, 5.2))
        for ax, kind, title in ((axes[0], "odom", "Odometry only (each robot aligned alone)"),
                                (axes[1], "final", "Final estimate (merged map) and loops")):
            for name, tr in data.trajectories.items():
                gt = tr["gt"][1]
                ax.plot(gt[:, 0], gt[:, 1], color=colour[name], alpha=0.25, linewidth=4)
                if kind in tr:
                    est = tr[kind][1]
                    ax.plot(est[:, 0], est[:, 1], color=colour[name], linewidth=1.2)
                    ax.plot(*est[0, :2], marker="o", color=colour[name], markersize=6)
            ax.set_title(title)
            ax.set_xlabel("x (m)")
            ax.set_aspect("equal", adjustable="datalim")
        axes[0].set_ylabel("y (m)")
        loops = accepted_loops(data)
        shown = set()
        if loops is not None:
            for _, lp in loops.iterrows():
                kind = "false" if not int(lp.get("true_loop", 1)) else str(lp["kind"])
                _, c, width, style = LOOP_STYLES.get(kind, LOOP_STYLES["intra"])
                axes[1].plot([lp["xa"], lp["xb"]], [lp["ya"], lp["yb"]], color=c, linewidth=width,
                             linestyle=style, marker="o", markersize=3, zorder=5)
                shown.add(kind)
        handles = [Line2D([], [], color=colour[n], linewidth=1.6, label=n) for n in data.robots]
        handles += [Line2D([], [], color="0.5", alpha=0.3, linewidth=4, label="ground truth"),
                    Line2D([], [], color="0.3", linewidth=1.2, label="estimate")]
        handles += [Line2D([], [], color=c, linewidth=w, linestyle=s, label=label)
                    for kind, (label, c, w, s) in LOOP_STYLES.items() if kind in shown]
        fig.tight_layout()
        fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), frameon=False,
                   ncol=min(len(handles), 5))
    return fig


def link_figure(data: RunData, bin_s: float = 5.0):
    """Per robot uplink: offered vs delivered rate, queue occupancy, dropped bytes."""
    import matplotlib.pyplot as plt

    tl = data.link_timeline
    if tl is None or tl.empty:
        return None
    up = tl[tl["direction"] == "up"]
    robots = [r for r in data.robots if r in set(up["robot"])] or sorted(set(up["robot"]))
    if not robots:
        return None
    rates = binned_rates(up, bin_s)
    capacity_bps = data.summary.uplink_rate_bps
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(robots), 3, figsize=(12, 1.2 + 2.2 * len(robots)),
                                 squeeze=False, sharex=True)
        for i, robot in enumerate(robots):
            g = up[up["robot"] == robot].sort_values("t_s")
            ax_rate, ax_queue, ax_drop = axes[i]
            if rates is not None:
                r = rates[rates["robot"] == robot]
                ax_rate.plot(r["t_s"], r["offered_kbps"], color="#ff7f0e", label="offered")
                ax_rate.plot(r["t_s"], r["delivered_kbps"], color="#1f77b4", label="delivered")
            if capacity_bps:
                ax_rate.axhline(capacity_bps / 1000, color="0.3", linestyle="--", linewidth=1,
                                label="link capacity")
            ax_rate.set_ylabel(f"{robot}\nkbit/s")
            ax_queue.step(g["t_s"], g["queue_bytes"] / 1000, where="post", color="#9467bd")
            ax_queue.set_ylabel("queue (kB)")
            ax_drop.plot(g["t_s"], g["dropped_bytes"] / 1000, color="#d62728")
            ax_drop.set_ylabel("dropped (kB, total)")
            if i == 0:
                ax_rate.set_title(f"uplink rate ({bin_s:g} s bins)")
                ax_queue.set_title("queue occupancy")
                ax_drop.set_title("bytes dropped so far")
                ax_rate.legend(loc="center right", fontsize=8, framealpha=0.85)
        for ax in axes[-1]:
            ax.set_xlabel("simulation time (s)")
        fig.tight_layout()
    return fig


def latency_figure(data: RunData):
    """Histogram of keyframe delivery latency per robot, with the messages that never arrived."""
    import matplotlib.pyplot as plt

    panels = [(k, lat) for k in ("global", "keyframe")
              if (lat := keyframe_latency_s(data, k)) is not None and not lat.empty]
    if not panels:
        return None
    colour = robot_colours(data.robots)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(panels), 1, figsize=(7.5, 0.4 + 3.2 * len(panels)),
                                 squeeze=False)
        for ax, (kind, lat) in zip(axes[:, 0], panels):
            values = lat["latency_s"].to_numpy(dtype=float)
            hi = float(np.nanmax(values)) if len(values) else 1.0
            bins = np.linspace(0.0, hi * 1.02 if hi > 0 else 1.0, 40)
            counts = _outcomes(data, kind)
            for robot in data.robots:
                v = lat.loc[lat["robot"] == robot, "latency_s"]
                if len(v):
                    ax.hist(v, bins=bins, histtype="step", linewidth=1.6,
                            color=colour.get(robot), label=f"{robot} ({len(v)} delivered)")
            name = "global signature" if kind == "global" else "keyframe"
            ax.set_xlabel(f"{name} delivery latency, keyframe creation to arrival (s)")
            ax.set_ylabel(f"{name}s")
            ax.set_title(f"{name.capitalize()} latency"
                         + (f" — not delivered: {counts}" if counts else ""))
            ax.legend(frameon=False)
        fig.tight_layout()
    return fig


def _outcomes(data: RunData, kind: str = "keyframe") -> str:
    m = data.messages
    if m is None or "outcome" not in m:
        return ""
    kf = m[m["kind"] == kind]
    counts = kf["outcome"].value_counts()
    parts = [f"{int(n)} {name}" for name, n in counts.items() if name != "delivered"]
    return ", ".join(parts)


def fmt(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)
