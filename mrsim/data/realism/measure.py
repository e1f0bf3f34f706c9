"""Measure one sequence: every realism statistic on the frames :mod:`.selection` picks.

:func:`measure_sequence` returns a :class:`SourceSamples`: per statistic, the values of every
frame, pair or window measured (the report summarises them by their median), the summed grey
histogram and a few sample frames for the figure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrsim.data.realism import stats
from mrsim.data.realism.selection import MOVING_GAPS, STATIC_GAP, Selection, select_frames

SYNTHETIC, REAL = "synthetic", "real"
SAMPLE_FRAMES = 4


@dataclass(frozen=True)
class Statistic:
    key: str
    label: str
    fmt: str  # format of a summary value
    group: str  # "frame", "static" or "moving"


def _moving(key: str, label: str, fmt: str) -> list[Statistic]:
    return [Statistic(f"{key}_gap{g}", f"{label}, {g} frame{'s' if g > 1 else ''} apart", fmt,
                      "moving") for g in MOVING_GAPS]


STATISTICS: tuple[Statistic, ...] = (
    Statistic("laplacian_var", "Laplacian variance (DN^2)", "{:,.0f}", "frame"),
    Statistic("shi_tomasi_corners", "Shi-Tomasi corners (3000, 0.01, 10)", "{:,.0f}", "frame"),
    Statistic("flat_fraction", "flat fraction (Sobel magnitude < 10)", "{:.3f}", "frame"),
    Statistic("static_brief_inliers", f"static BRIEF-256 F-RANSAC inliers, {STATIC_GAP} frames "
              "apart", "{:,.0f}", "static"),
    Statistic("temporal_noise_dn", "temporal noise (DN), static, adjacent frames", "{:.2f}",
              "static"),
    Statistic(f"temporal_noise_dn_gap{STATIC_GAP}",
              f"temporal noise (DN), static, {STATIC_GAP} frames apart", "{:.2f}", "static"),
    Statistic("intensity_mean_dn", "intensity mean (DN)", "{:.1f}", "frame"),
    Statistic("intensity_p5_dn", "intensity 5th percentile (DN)", "{:.0f}", "frame"),
    Statistic("intensity_p50_dn", "intensity median (DN)", "{:.0f}", "frame"),
    Statistic("intensity_p95_dn", "intensity 95th percentile (DN)", "{:.0f}", "frame"),
    Statistic("saturated_fraction", f"saturated fraction (>= {stats.SATURATED_DN} DN)", "{:.4f}",
              "frame"),
    Statistic("dark_fraction", f"dark fraction (<= {stats.DARK_DN} DN)", "{:.4f}", "frame"),
    Statistic("corner_spread", "corner spread (8x6 cells with a corner)", "{:.3f}", "frame"),
    *_moving("klt_survival", "moving: KLT survival", "{:.3f}"),
    *_moving("moving_brief_inliers", "moving: BRIEF-256 F-RANSAC inliers", "{:,.0f}"),
)
STATISTIC_KEYS = tuple(s.key for s in STATISTICS)


@dataclass(frozen=True)
class SourceSamples:
    """Everything measured on one sequence. ``samples[key]`` holds one value per frame (per-
    frame statistics), static window or moving window; empty where none was found."""

    name: str
    kind: str  # SYNTHETIC or REAL
    origin: str
    selection: Selection
    samples: dict[str, np.ndarray]
    histogram: np.ndarray  # (256,) grey-level counts over the spread frames
    sample_frames: tuple[np.ndarray, ...] = field(default=(), repr=False)

    def median(self, key: str) -> float:
        values = self.samples.get(key, np.zeros(0))
        return float(np.median(values)) if len(values) else float("nan")


def _frame_samples(sequence, indices) -> tuple[dict[str, list[float]], np.ndarray]:
    out: dict[str, list[float]] = {s.key: [] for s in STATISTICS if s.group == "frame"}
    hist = np.zeros(256, dtype=np.int64)
    for i in indices:
        img = sequence.image(i, 0)
        out["laplacian_var"].append(stats.laplacian_variance(img))
        out["shi_tomasi_corners"].append(stats.shi_tomasi_corners(img))
        out["flat_fraction"].append(stats.flat_fraction(img))
        summary = stats.intensity_summary(img)
        out["intensity_mean_dn"].append(summary.mean_dn)
        out["intensity_p5_dn"].append(summary.p5_dn)
        out["intensity_p50_dn"].append(summary.p50_dn)
        out["intensity_p95_dn"].append(summary.p95_dn)
        out["saturated_fraction"].append(summary.saturated_fraction)
        out["dark_fraction"].append(summary.dark_fraction)
        out["corner_spread"].append(stats.corner_spread(img))
        hist += stats.intensity_histogram(img)
    return out, hist


def _static_samples(sequence, starts) -> dict[str, list[float]]:
    noise_far = f"temporal_noise_dn_gap{STATIC_GAP}"
    out: dict[str, list[float]] = {"static_brief_inliers": [], "temporal_noise_dn": [],
                                   noise_far: []}
    for s in starts:
        first, second, last = (sequence.image(k, 0) for k in (s, s + 1, s + STATIC_GAP))
        out["static_brief_inliers"].append(
            stats.f_ransac_inliers(stats.describe(first), stats.describe(last)))
        out["temporal_noise_dn"].append(stats.temporal_noise_dn(first, second))
        out[noise_far].append(stats.temporal_noise_dn(first, last))
    return out


def _moving_samples(sequence, starts) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {s.key: [] for s in STATISTICS if s.group == "moving"}
    for s in starts:
        frames = [sequence.image(k, 0) for k in range(s, s + max(MOVING_GAPS) + 1)]
        survival = stats.klt_survival(frames)
        first = stats.describe(frames[0])
        for g in MOVING_GAPS:
            out[f"klt_survival_gap{g}"].append(float(survival[g - 1]))
            out[f"moving_brief_inliers_gap{g}"].append(
                stats.f_ransac_inliers(first, stats.describe(frames[g])))
    return out


def measure_sequence(sequence, kind: str, *, frames: int = 40, static_windows: int = 24,
                     moving_windows: int = 12, name: str | None = None) -> SourceSamples:
    """Every statistic of :data:`STATISTICS` on ``sequence`` (a
    :class:`mrsim.data.types.Sequence`)."""
    if kind not in (SYNTHETIC, REAL):
        raise ValueError(f"kind must be '{SYNTHETIC}' or '{REAL}', got {kind!r}")
    selection = select_frames(sequence, frames=frames, static_windows=static_windows,
                              moving_windows=moving_windows)
    samples, hist = _frame_samples(sequence, selection.spread)
    samples |= _static_samples(sequence, selection.static)
    samples |= _moving_samples(sequence, selection.moving)
    # frames from inside the recording (its ends may rest on a take-off table)
    at = np.linspace(0, len(selection.spread) - 1, SAMPLE_FRAMES + 2)[1:-1].round().astype(int)
    shown = [selection.spread[i] for i in np.unique(at)] if selection.spread else []
    return SourceSamples(
        name=name or sequence.name, kind=kind, origin=str(sequence.origin), selection=selection,
        samples={k: np.asarray(v, dtype=np.float64) for k, v in samples.items()},
        histogram=hist, sample_frames=tuple(sequence.image(i, 0) for i in shown),
    )
