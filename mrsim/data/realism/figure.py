"""``realism.png``: sample frames (synthetic and real, same scale and grey range) above the
distributions of the statistics, synthetic against real."""

from __future__ import annotations

import numpy as np

from mrsim.data.realism.measure import REAL, SYNTHETIC
from mrsim.data.realism.selection import MOVING_GAPS

COLOURS = {SYNTHETIC: "#d95f02", REAL: "#1b9e77"}
COLUMNS = 4
BOXED = ("laplacian_var", "shi_tomasi_corners", "flat_fraction", "static_brief_inliers",
         "temporal_noise_dn", "intensity_mean_dn", "saturated_fraction", "corner_spread")
SHORT = {"laplacian_var": "Laplacian variance (DN²)", "shi_tomasi_corners": "Shi-Tomasi corners",
         "flat_fraction": "flat fraction (|∇| < 10)",
         "static_brief_inliers": "static BRIEF F-RANSAC inliers",
         "temporal_noise_dn": "temporal noise (DN)", "intensity_mean_dn": "mean intensity (DN)",
         "saturated_fraction": "saturated fraction (≥ 250)",
         "corner_spread": "corner spread (8x6 cells)"}


def _round_robin(report, kind: str, count: int) -> list[tuple[str, np.ndarray]]:
    sources = report.of_kind(kind)
    out = []
    for i in range(max((len(s.sample_frames) for s in sources), default=0)):
        out += [(s.name, s.sample_frames[i]) for s in sources if i < len(s.sample_frames)]
    return out[:count]


def _frames_row(fig, grid, row: int, frames, kind: str) -> None:
    for c in range(COLUMNS):
        ax = fig.add_subplot(grid[row, c])
        ax.set_axis_off()
        if c < len(frames):
            name, img = frames[c]
            ax.imshow(img, cmap="gray", vmin=0, vmax=255, interpolation="antialiased")
            ax.set_title(f"{kind}: {name}", fontsize=9, color=COLOURS[kind])
        elif c == 0:
            ax.text(0.5, 0.5, f"no {kind} frames", ha="center", va="center", fontsize=10)


def _box(ax, report, key: str) -> None:
    data, labels, colours = [], [], []
    for kind in (SYNTHETIC, REAL):
        values = report.pooled(key, kind)
        if len(values):
            data.append(values)
            labels.append(f"{kind}\nn={len(values)}")
            colours.append(COLOURS[kind])
    ax.set_title(SHORT[key], fontsize=9)
    if not data:
        ax.text(0.5, 0.5, "not measured", ha="center", va="center", transform=ax.transAxes)
        return
    parts = ax.boxplot(data, tick_labels=labels, patch_artist=True, widths=0.5,
                       medianprops={"color": "black"})
    for patch, colour in zip(parts["boxes"], colours):
        patch.set_facecolor(colour)
        patch.set_alpha(0.6)
    ax.tick_params(labelsize=8)
    ax.grid(axis="y", alpha=0.3)


def _histogram(ax, report) -> None:
    top = 1e-6
    for kind in (SYNTHETIC, REAL):
        sources = report.of_kind(kind)
        if sources:
            hist = np.sum([s.histogram for s in sources], axis=0).astype(float)
            share = hist / max(hist.sum(), 1.0)
            ax.plot(np.arange(256), share, color=COLOURS[kind],
                    label=f"{kind} ({share[0]:.1%} at 0, {share[255]:.1%} at 255)")
            top = max(top, float(share[1:255].max()))
    ax.set_ylim(0, 1.15 * top)  # the clipped ends (0 and 255 DN) are in the legend
    ax.set_title("grey-level histogram (spread frames)", fontsize=9)
    ax.set_xlabel("DN", fontsize=8)
    ax.set_xlim(0, 255)
    ax.tick_params(labelsize=8)
    ax.legend(fontsize=7)


def _against_gap(ax, report, prefix: str, title: str) -> None:
    gaps = np.asarray(MOVING_GAPS)
    drawn = False
    for kind in (SYNTHETIC, REAL):
        pooled = [report.pooled(f"{prefix}_gap{g}", kind) for g in gaps]
        if not all(len(v) for v in pooled):
            continue
        q = np.array([np.percentile(v, [25, 50, 75]) for v in pooled])
        ax.fill_between(gaps, q[:, 0], q[:, 2], color=COLOURS[kind], alpha=0.25)
        ax.plot(gaps, q[:, 1], "o-", color=COLOURS[kind], label=f"{kind} (n={len(pooled[0])})")
        drawn = True
    missing = [k for k in (SYNTHETIC, REAL) if not len(report.pooled(f"{prefix}_gap1", k))]
    if missing:
        ax.text(0.5, 0.04, "no moving windows: " + ", ".join(missing), ha="center",
                transform=ax.transAxes, fontsize=8, color="0.3")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("frame gap", fontsize=8)
    ax.set_xticks(gaps)
    ax.tick_params(labelsize=8)
    ax.grid(alpha=0.3)
    if drawn:
        ax.legend(fontsize=8)


def _ratios(ax, report) -> None:
    """The headline ratios as text, in the spare panel."""
    rows = {r.key: r for r in report.rows()}
    lines = ["synthetic / real (medians)", ""]
    for key in BOXED:
        ratio = rows[key].ratio
        lines.append(f"{SHORT[key]}: " + (f"{ratio:.2f}x" if np.isfinite(ratio) else "-"))
    ax.text(0.02, 0.98, "\n".join(lines), va="top", ha="left", fontsize=9, family="monospace",
            transform=ax.transAxes)


def realism_figure(report):
    """A matplotlib Figure (Agg) of ``report``; the caller saves and closes it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stat_rows = -(-(len(BOXED) + 3) // COLUMNS)
    fig = plt.figure(figsize=(4.2 * COLUMNS, 2.9 * 2 + 3.2 * stat_rows), layout="constrained")
    grid = fig.add_gridspec(2 + stat_rows, COLUMNS, height_ratios=[2.9] * 2 + [3.2] * stat_rows)
    _frames_row(fig, grid, 0, _round_robin(report, SYNTHETIC, COLUMNS), SYNTHETIC)
    _frames_row(fig, grid, 1, _round_robin(report, REAL, COLUMNS), REAL)
    panels = [fig.add_subplot(grid[2 + i // COLUMNS, i % COLUMNS])
              for i in range(stat_rows * COLUMNS)]
    for ax, key in zip(panels, BOXED):
        _box(ax, report, key)
    rest = panels[len(BOXED):]
    _histogram(rest[0], report)
    _against_gap(rest[1], report, "klt_survival", "moving: KLT track survival")
    _against_gap(rest[2], report, "moving_brief_inliers", "moving: BRIEF F-RANSAC inliers")
    for ax in rest[3:]:
        ax.set_axis_off()
    if len(rest) > 3:
        _ratios(rest[3], report)
    appearance = report.appearance or "default"
    fig.suptitle(f"realism: synthetic (appearance {appearance}) against real cam0 frames",
                 fontsize=12)
    return fig
