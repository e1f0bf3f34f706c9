"""Figures of a sweep: accuracy and delivery against link bandwidth, heatmaps, a Pareto plot.

Every function takes the tidy results table (one row per run, as ``results.csv``) and returns a
matplotlib Figure, or ``None`` when the sweep does not vary what the figure needs (one
bandwidth only, say). :func:`write_figures` saves them all. Lines are one per *series*: the
run's label when it has one, else its descriptor, plus any other swept key that is not a
plotted dimension (``brief256, features=1000``). Error bars are one standard deviation over
seeds. An unlimited link is drawn to the right of the fastest finite one, at "∞".
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mrsim.atomic import atomic_path
from mrsim.experiments.store import COLUMNS as COL
from mrsim.experiments.store import labels, read_results

DESCRIPTOR_ORDER = ("brief256", "orb256", "sift128", "hardnet64", "sosnet64", "hynet64",
                    "student64")
# swept keys that are plotted dimensions (not part of a series' name)
PLOTTED_KEYS = {"descriptor", "link", "uplink", "network.uplink", "seed", "keyframe_rate",
                "keyframe-rate", "keyframes.rate_hz", "loss", "label", "scenario",
                "world.appearance", "appearance"}
APPEARANCE_ORDER = ("easy", "euroc", "hard")
CM_PER_M = 100.0
DODGE_DECADES = 0.012  # series side by side on the log bandwidth axis
STYLE = {"font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "legend.fontsize": 9,
         "xtick.labelsize": 9, "ytick.labelsize": 9, "lines.linewidth": 1.6,
         "lines.markersize": 5, "axes.grid": True, "grid.alpha": 0.3, "savefig.dpi": 150}


def prepare(df, extra_keys: Iterable[str] = ()):
    """Finished runs with ``series`` and ``x`` (bandwidth position; unlimited -> right end)."""
    df = df.copy()
    df[COL.label] = labels(df)
    extra = [k for k in extra_keys if k in df.columns and k not in PLOTTED_KEYS
             and df[k].nunique(dropna=False) > 1]

    head = [lab or str(d) for lab, d in zip(df[COL.label], df[COL.descriptor])]
    # a key names a series only where it varies among the runs of that label or descriptor
    # (a labelled configuration such as "ccm-like" already says what it sets)
    varying = {k: df.groupby(pd.Series(head, index=df.index))[k].transform(
        lambda col: col.nunique(dropna=False) > 1) for k in extra} if len(df) else {}

    def series(i, name) -> str:
        return ", ".join([name] + [f"{k}={_short(df.at[i, k])}" for k in extra
                                   if varying[k].at[i] and not pd.isna(df.at[i, k])])

    df["series"] = [series(i, name) for i, name in zip(df.index, head)] if len(df) else []
    # the world a run saw is a panel of its own (never averaged into another world's series)
    df["appearance"] = df["world.appearance"] if "world.appearance" in df else None
    rate = df[COL.link_rate_bps].astype(float)
    finite = rate[rate.apply(math.isfinite)]
    df["x"] = rate.where(rate.apply(math.isfinite), unlimited_x(finite.max() if len(finite) else None))
    return df


def unlimited_x(max_finite_bps: float | None) -> float:
    return 4.0 * max_finite_bps if max_finite_bps and math.isfinite(max_finite_bps) else 1e6


def series_order(names: Iterable[str]) -> list[str]:
    def key(name: str):
        head = name.split(",")[0]
        return (DESCRIPTOR_ORDER.index(head) if head in DESCRIPTOR_ORDER else len(DESCRIPTOR_ORDER),
                name)

    return sorted(set(names), key=key)


def colours(names: Sequence[str]) -> dict[str, Any]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return {name: cmap(i % 10) for i, name in enumerate(series_order(names))}


def rate_label(rate_bps: float) -> str:
    if not math.isfinite(rate_bps):
        return "∞"
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if rate_bps >= scale:
            return f"{rate_bps / scale:g}{unit}"
    return f"{rate_bps:g}"


def _short(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _bandwidth_axis(ax, df) -> None:
    ax.set_xscale("log")
    ticks = sorted(set(zip(df["x"], df[COL.link_rate_bps].astype(float))))
    ax.set_xticks([x for x, _ in ticks])
    ax.set_xticklabels([rate_label(r) for _, r in ticks])
    ax.minorticks_off()


def appearances(df) -> list:
    """The world appearances among the runs, in the order easy, euroc, hard ([None]: not set)."""
    if "appearance" not in df or df["appearance"].isna().all():
        return [None]
    found = set(df["appearance"].dropna())
    return sorted(found, key=lambda a: (APPEARANCE_ORDER.index(a) if a in APPEARANCE_ORDER
                                        else len(APPEARANCE_ORDER), a))


def _facets(df):
    """Panels: one column per keyframe rate and world appearance, one row per loss rate (when
    they vary)."""
    rates = sorted(df[COL.keyframe_rate_hz].dropna().unique()) or [None]
    columns = [(r, a) for a in appearances(df) for r in rates]
    losses = sorted(df[COL.loss].fillna(0.0).unique()) if COL.loss in df else [0.0]
    return columns, losses


def _in_panel(df, rate, appearance):
    if rate is not None:
        df = df[df[COL.keyframe_rate_hz] == rate]
    if appearance is not None:
        df = df[df["appearance"] == appearance]
    return df


def _panel_title(rate, loss, n_losses: int, appearance=None) -> str:
    parts = [f"world {appearance}"] if appearance is not None else []
    parts += [f"keyframes {rate:g} Hz"] if rate is not None else []
    if n_losses > 1:
        parts.append(f"{loss * 100:g}% packet loss")
    return ", ".join(parts)


def bandwidth_lines(df, metric: str, ylabel: str, *, scale: float = CM_PER_M,
                    reference: str | None = None, reference_label: str = "", ylim=None,
                    log_y: bool | str = False):
    """``metric`` (mean ± std over seeds) against link bandwidth, one line per series.

    ``log_y="auto"``: a log y axis when the values span more than ``LOG_Y_SPAN`` (one failing
    descriptor would otherwise flatten the differences between the others).
    """
    import matplotlib.pyplot as plt

    df = df[df[metric].notna()]
    if df[COL.link_rate_bps].nunique() < 2:
        return None
    columns, losses = _facets(df)
    ncols, nrows = len(columns), len(losses)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True,
                                 figsize=(min(2.2 + 3.0 * ncols, 14), 1.4 + 2.6 * nrows))
        colour = colours(df["series"])
        for i, loss in enumerate(losses):
            for j, (rate, appearance) in enumerate(columns):
                ax = axes[i][j]
                sub = df[(df[COL.loss].fillna(0.0) == loss)] if COL.loss in df else df
                sub = _in_panel(sub, rate, appearance)
                names = series_order(sub["series"])
                for k, name in enumerate(names):
                    g = sub[sub["series"] == name].groupby("x")[metric]
                    mean, std = g.mean() * scale, g.std().fillna(0.0) * scale
                    dodge = 10 ** (DODGE_DECADES * (k - (len(names) - 1) / 2))  # error bars apart
                    ax.errorbar(mean.index * dodge, mean.values, yerr=std.values, marker="o",
                                capsize=3, color=colour[name], label=name)
                if reference and reference in sub and sub[reference].notna().any():
                    ax.axhline(sub[reference].mean() * scale, color="0.4", linestyle="--",
                               linewidth=1.2, label=reference_label)
                _bandwidth_axis(ax, df)
                ax.set_title(_panel_title(rate, loss, nrows, appearance))
                if i == nrows - 1:
                    ax.set_xlabel("uplink capacity per robot (bit/s)")
                if j == 0:
                    ax.set_ylabel(ylabel)
                if ylim:
                    ax.set_ylim(*ylim)
        if log_y == "auto":
            values = df[metric].to_numpy(dtype=float) * scale
            if reference and reference in df:
                values = np.concatenate([values, df[reference].to_numpy(dtype=float) * scale])
            log_y = _wide_span(values)
        if log_y:
            _log_y(axes[0][0])
        fig.tight_layout()
        _legend_below(fig, axes)
    return fig


LOG_Y_SPAN = 6.0


def _wide_span(values: np.ndarray) -> bool:
    """True when the finite positive ``values`` span more than ``LOG_Y_SPAN`` (log axis)."""
    values = values[np.isfinite(values) & (values > 0)]
    return len(values) > 0 and values.max() > LOG_Y_SPAN * values.min()


def _log_y(ax) -> None:
    """Log y axis (shared by the panels) labelled with plain numbers: 2, 3, 5, 10, 20, 30..."""
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 3.0, 5.0)))
    fmt = ScalarFormatter()
    fmt.set_scientific(False)
    ax.yaxis.set_major_formatter(fmt)
    ax.yaxis.set_minor_formatter(NullFormatter())


def _legend_below(fig, axes) -> None:
    """One legend for all panels, in rows under the figure (saved with bbox_inches=tight)."""
    handles: dict[str, Any] = {}
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    fig.legend(list(handles.values()), list(handles), loc="upper center", frameon=False,
               ncol=min(len(handles), 4), bbox_to_anchor=(0.5, 0.0))


def ate_heatmaps(df, metric: str = COL.ate_rmse_m_joint):
    """Mean ATE over keyframe rate x bandwidth, one panel per series, one colour scale."""
    import matplotlib.pyplot as plt
    import numpy as np

    df = df[df[metric].notna()]
    if COL.loss in df and df[COL.loss].nunique() > 1:
        df = df[df[COL.loss].fillna(0.0) == df[COL.loss].fillna(0.0).min()]
    if df[COL.keyframe_rate_hz].nunique() < 2 or df[COL.link_rate_bps].nunique() < 2:
        return None
    if len(appearances(df)) > 1:  # one panel per series and world
        df = df.assign(series=df["series"] + ", world " + df["appearance"].astype(str))
    names = series_order(df["series"])
    tables = {n: df[df["series"] == n].pivot_table(index=COL.keyframe_rate_hz, columns="x",
                                                  values=metric, aggfunc="mean") * CM_PER_M
              for n in names}
    vmin = min(float(np.nanmin(t.values)) for t in tables.values())
    vmax = max(float(np.nanmax(t.values)) for t in tables.values())
    xs = sorted(df["x"].unique())
    rate_of = dict(zip(df["x"], df[COL.link_rate_bps].astype(float)))
    ncols = min(3, len(names))
    nrows = math.ceil(len(names) / ncols)
    with plt.rc_context({**STYLE, "axes.grid": False}):
        fig, axes = plt.subplots(nrows, ncols, squeeze=False,
                                 figsize=(1.0 + 3.6 * ncols, 0.8 + 2.8 * nrows))
        image = None
        for ax, name in zip(axes.flat, names):
            t = tables[name].reindex(columns=xs)
            image = ax.imshow(t.values, origin="lower", aspect="auto", cmap="magma_r",
                              vmin=vmin, vmax=vmax)
            for (r, c), v in np.ndenumerate(t.values):
                if np.isfinite(v):
                    light = (v - vmin) / (vmax - vmin or 1.0) > 0.55
                    ax.text(c, r, f"{v:.1f}", ha="center", va="center", fontsize=8,
                            color="white" if light else "black")
            ax.set_xticks(range(len(xs)))
            ax.set_xticklabels([rate_label(rate_of[x]) for x in xs], rotation=45)
            ax.set_yticks(range(len(t.index)))
            ax.set_yticklabels([f"{r:g}" for r in t.index])
            ax.set_title(name)
            ax.set_xlabel("uplink capacity (bit/s)")
            ax.set_ylabel("keyframe rate (Hz)")
        for ax in list(axes.flat)[len(names):]:
            ax.set_visible(False)
        fig.tight_layout(rect=(0, 0, 0.9, 1))
        cax = fig.add_axes((0.915, 0.15, 0.018, 0.7))
        fig.colorbar(image, cax=cax, label="final ATE RMSE, merged map (cm)")
    return fig


def pareto_front(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """The points no other point beats in both coordinates (lower is better), by x."""
    front: list[tuple[float, float]] = []
    for x, y in sorted(points):
        if not front or y < front[-1][1]:
            front.append((x, y))
    return front


def pareto(df, metric: str = COL.ate_rmse_m_joint, cost: str = COL.uplink_kbps):
    """ATE against the uplink rate actually used, one marker per configuration (seed mean);
    one panel per scenario when the sweep varies it (single- and multi-robot runs apart)."""
    import matplotlib.pyplot as plt

    df = df[df[metric].notna() & df[cost].notna() & (df[cost] > 0)]
    if len(df) < 2:
        return None
    keys = [k for k in (COL.scenario, "appearance", "series", COL.link_rate_bps,
                        COL.keyframe_rate_hz, COL.loss) if k in df]
    mean = df.groupby(keys, dropna=False)[[metric, cost]].mean().reset_index()
    # in sweep order
    scenarios = list(dict.fromkeys(df[COL.scenario].dropna())) if COL.scenario in df else []
    scenarios = scenarios if len(scenarios) > 1 else [None]
    worlds = appearances(mean) if len(appearances(mean)) > 1 else [None]
    panels = []
    for sc in scenarios:
        for world in worlds:
            part = mean if sc is None else mean[mean[COL.scenario] == sc]
            part = part if world is None else part[part["appearance"] == world]
            title = ", ".join(str(v) for v in (sc, None if world is None else f"world {world}")
                              if v is not None)
            panels.append((title or None, part))
    rates = (sorted(mean[COL.keyframe_rate_hz].dropna().unique())
             if COL.keyframe_rate_hz in mean else [])
    marker = {r: "osD^v<>p*h"[i % 10] for i, r in enumerate(rates)}
    colour = colours(mean["series"])
    with plt.rc_context(STYLE):
        n = len(panels)
        fig, axes = plt.subplots(1, n, figsize=(6.8 if n == 1 else 3.1 * n + 1.0, 4.2),
                                 sharey=True, squeeze=False)
        for ax, (scenario, part) in zip(axes[0], panels):
            for name in series_order(part["series"]):
                g = part[part["series"] == name]
                for rate, h in (g.groupby(COL.keyframe_rate_hz) if rates else [(None, g)]):
                    ax.scatter(h[cost], h[metric] * CM_PER_M, color=colour[name], s=30,
                               alpha=0.85, marker=marker.get(rate, "o"), edgecolors="none")
            front = pareto_front(list(zip(part[cost], part[metric] * CM_PER_M)))
            ax.step([x for x, _ in front], [y for _, y in front], where="post", color="black",
                    linewidth=1.2, marker="o", markersize=9, markerfacecolor="none")
            _kbps_axis(ax, part[cost].to_numpy(dtype=float))
            ax.set_xlabel("uplink used per robot (kbit/s)")
            if scenario is not None:
                ax.set_title(str(scenario))
        if _wide_span(mean[metric].to_numpy(dtype=float)):
            _log_y(axes[0][0])
        axes[0][0].set_ylabel("final ATE RMSE, merged map (cm)")
        for name in series_order(mean["series"]):
            axes[0][-1].plot([], [], color=colour[name], linewidth=6, label=name)  # swatches
        if len(rates) > 1:
            for rate in rates:
                axes[0][-1].scatter([], [], color="0.4", marker=marker[rate],
                                    label=f"{rate:g} Hz keyframes")
        axes[0][-1].plot([], [], color="black", linewidth=1.2, marker="o", markersize=9,
                         markerfacecolor="none", label="Pareto front")
        fig.suptitle("Accuracy against the bandwidth actually used (seed means)", fontsize=10)
        axes[0][-1].legend(loc="center left", bbox_to_anchor=(1.02, 0.5), frameon=False)
        fig.tight_layout()
    return fig


def _kbps_axis(ax, kbps: np.ndarray) -> None:
    """Log x axis labelled in plain numbers: 1-2-5 per decade over a wide span, 1-2-3-5 over a
    few times, denser within 3x (so a span like 700-1,600 kbit/s still has labelled ticks)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_xscale("log")
    lo, hi = float(np.min(kbps)), float(np.max(kbps))
    ax.set_xlim(lo / 1.25, hi * 1.25)
    if hi > 30 * lo:
        subs = (1.0, 2.0, 5.0)
    elif hi > 3 * lo:
        subs = (1.0, 2.0, 3.0, 5.0)
    else:
        subs = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=subs))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:,.0f}" if v >= 1 else f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())  # no crowded minor labels within a decade


FIGURES = (
    ("ate_vs_bandwidth", lambda df: bandwidth_lines(
        df, COL.ate_rmse_m_joint, "final ATE RMSE, merged map (cm)",
        reference=COL.ate_rmse_m_joint_odom, reference_label="odometry only", log_y="auto")),
    ("online_ate_vs_bandwidth", lambda df: bandwidth_lines(
        df, COL.ate_rmse_m_joint_online, "online ATE RMSE, merged (cm)",
        reference=COL.ate_rmse_m_joint_odom, reference_label="odometry only", log_y="auto")),
    ("delivered_vs_bandwidth", lambda df: bandwidth_lines(
        df, COL.delivered_ratio, "keyframes delivered (%)", scale=100.0, ylim=(0, 105))),
    ("ate_heatmap", ate_heatmaps),
    ("pareto", pareto),
)


def sweep_keys(results_dir: Path) -> list[str]:
    """The keys a sweep varies, from its ``sweep.json`` (empty if there is none)."""
    path = Path(results_dir) / "sweep.json"
    if not path.is_file():
        return []
    definition = json.loads(path.read_text())
    keys = list(definition.get("axes", {}))
    keys += [k for run in definition.get("runs", []) for k in run]
    return list(dict.fromkeys(keys))


def write_figures(results_dir: str | Path, out_dir: str | Path | None = None, *,
                  formats: Sequence[str] = ("png", "svg"), df=None) -> list[Path]:
    """Every figure the sweep's results allow, as ``<name>.<format>`` in ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results_dir = Path(results_dir)
    out_dir = Path(out_dir) if out_dir else results_dir
    table = prepare(read_results(results_dir) if df is None else df, sweep_keys(results_dir))
    written = []
    for name, make in FIGURES:
        fig = make(table) if len(table) else None
        if fig is None:
            continue
        for fmt in formats:
            path = out_dir / f"{name}.{fmt}"
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=fmt, bbox_inches="tight")
            written.append(path)
        plt.close(fig)
    return written
