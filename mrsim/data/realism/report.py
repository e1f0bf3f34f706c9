"""The realism report: synthetic against real statistics, side by side.

:func:`build_report` opens the sources (synthetic sequences with a chosen appearance, real ASL
folders), measures each (:func:`mrsim.data.realism.measure.measure_sequence`) and returns a
:class:`RealismReport`; :meth:`RealismReport.rows` pools each side's samples and takes the
median; :func:`table_text` prints them, :func:`write_report` writes ``realism.json``,
``realism.csv`` and ``realism.png``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrsim.data.realism.measure import REAL, STATISTICS, SYNTHETIC, SourceSamples, measure_sequence
from mrsim.data.realism.selection import FROM_IMAGES
from mrsim.errors import ConfigError, DatasetError, allowed_list, did_you_mean

DEFAULT_SEQUENCES = ("MH_01", "MH_02", "MH_03")
DEFAULT_REAL = "euroc_v101_micro"  # under the shared data folder beside the repository


def shared_data_dir() -> Path:
    """``$MRSIM_SHARED_DATA``, else ``../shared/data`` beside the repository."""
    env = os.environ.get("MRSIM_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[3].parent / "shared" / "data"


def default_real_folders() -> tuple[Path, ...]:
    """The shared real EuRoC frames when they are there, else none."""
    folder = shared_data_dir() / DEFAULT_REAL
    return (folder,) if folder.is_dir() else ()


@dataclass(frozen=True)
class Row:
    key: str
    label: str
    fmt: str
    synthetic: float  # median of every synthetic sample, NaN without any
    real: float
    per_source: tuple[float, ...]  # one median per source, in the report's order

    @property
    def ratio(self) -> float:
        """synthetic / real, NaN where either is missing or real is 0."""
        if not (math.isfinite(self.synthetic) and math.isfinite(self.real)) or self.real == 0:
            return float("nan")
        return self.synthetic / self.real


@dataclass(frozen=True)
class RealismReport:
    sources: tuple[SourceSamples, ...]
    appearance: str | None  # the synthetic world's appearance (None: a world without any)

    def of_kind(self, kind: str) -> tuple[SourceSamples, ...]:
        return tuple(s for s in self.sources if s.kind == kind)

    def pooled(self, key: str, kind: str) -> np.ndarray:
        parts = [s.samples.get(key, np.zeros(0)) for s in self.of_kind(kind)]
        return np.concatenate(parts) if parts else np.zeros(0)

    def rows(self) -> list[Row]:
        def median(values: np.ndarray) -> float:
            return float(np.median(values)) if len(values) else float("nan")

        return [Row(s.key, s.label, s.fmt, median(self.pooled(s.key, SYNTHETIC)),
                    median(self.pooled(s.key, REAL)),
                    tuple(src.median(s.key) for src in self.sources)) for s in STATISTICS]

    def notes(self) -> list[str]:
        """What a reader must know to read the table: sources, counts, how motion was found."""
        lines = []
        for s in self.sources:
            sel = s.selection
            lines.append(
                f"{s.kind} {s.name}: {len(sel.spread)} frames, {len(sel.static)} static pairs, "
                f"{len(sel.moving)} moving windows; still/moving from {sel.motion_from} "
                f"({sel.still_steps} still and {sel.moving_steps} moving frame steps of "
                f"{sel.examined_steps} examined)  [{s.origin}]")
        if not self.of_kind(REAL):
            lines.append("no real frames given (--real ASL_FOLDER): synthetic column only")
        if any(s.selection.motion_from == FROM_IMAGES for s in self.sources):
            lines.append("sources without ground truth are classified still/moving by the median "
                         "KLT motion of their corners between consecutive frames")
        return lines


def _fmt(value: float, fmt: str) -> str:
    return "-" if not math.isfinite(value) else fmt.format(value)


def _ratio_text(ratio: float) -> str:
    return "-" if not math.isfinite(ratio) else f"{ratio:.2f}x"


def table_text(report: RealismReport) -> str:
    """The table a user reads: statistic | synthetic | real | ratio [| one column per source]."""
    header = ["statistic", "synthetic", "real", "ratio"]
    several = len(report.of_kind(SYNTHETIC)) > 1 or len(report.of_kind(REAL)) > 1
    if several:
        header += [s.name for s in report.sources]
    body = []
    for row in report.rows():
        cells = [row.label, _fmt(row.synthetic, row.fmt), _fmt(row.real, row.fmt),
                 _ratio_text(row.ratio)]
        if several:
            cells += [_fmt(v, row.fmt) for v in row.per_source]
        body.append(cells)
    widths = [max(len(r[c]) for r in [header, *body]) for c in range(len(header))]

    def line(cells: list[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                         for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    title = ("synthetic appearance: " + report.appearance) if report.appearance else \
        "synthetic appearance: none (a world without appearances)"
    out = [title, "", line(header), line(["-" * w for w in widths]), *map(line, body), ""]
    out += report.notes()
    return "\n".join(out)


def report_dict(report: RealismReport) -> dict:
    """``realism.json``: the table, plus every source's selection and raw samples."""
    def num(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None

    return {
        "appearance": report.appearance,
        "statistics": [
            {"key": r.key, "label": r.label, "synthetic": num(r.synthetic), "real": num(r.real),
             "ratio": num(r.ratio),
             "per_source": {s.name: num(v) for s, v in zip(report.sources, r.per_source)}}
            for r in report.rows()],
        "sources": [
            {"name": s.name, "kind": s.kind, "origin": s.origin,
             "motion_from": s.selection.motion_from, "still_steps": s.selection.still_steps,
             "moving_steps": s.selection.moving_steps,
             "examined_steps": s.selection.examined_steps,
             "spread_frames": list(s.selection.spread), "static_starts": list(s.selection.static),
             "moving_starts": list(s.selection.moving),
             "samples": {k: [float(x) for x in v] for k, v in s.samples.items()}}
            for s in report.sources],
        "notes": report.notes(),
    }


def report_csv(report: RealismReport) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["statistic", "label", "synthetic", "real", "ratio",
                *(s.name for s in report.sources)])
    for r in report.rows():
        w.writerow([r.key, r.label, *(("" if not math.isfinite(v) else f"{v:.6g}")
                                      for v in (r.synthetic, r.real, r.ratio, *r.per_source))])
    return buf.getvalue()


def write_report(report: RealismReport, out_dir: str | os.PathLike) -> list[Path]:
    """``realism.json``, ``realism.csv`` and ``realism.png`` in ``out_dir``, each atomically."""
    from mrsim.atomic import atomic_write, atomic_write_text
    from mrsim.data.realism.figure import realism_figure

    out_dir = Path(out_dir)
    paths = [out_dir / "realism.json", out_dir / "realism.csv", out_dir / "realism.png"]
    atomic_write_text(paths[0], json.dumps(report_dict(report), indent=2) + "\n")
    atomic_write_text(paths[1], report_csv(report))
    fig = realism_figure(report)
    try:
        atomic_write(paths[2], lambda f: fig.savefig(f, format="png", dpi=110))
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return paths


# -- opening the sources -----------------------------------------------------------------------


def check_appearance(appearance: str | None) -> str | None:
    """The appearance name to build the synthetic world with: ``appearance``, or the world's
    default (None where the world has no appearances). An unknown name is a one-line error; so
    is asking for one in a build whose synthetic world has no appearances."""
    from mrsim.data import synth

    known = tuple(getattr(synth, "APPEARANCES", ()))
    if appearance is None:
        return getattr(synth, "DEFAULT_APPEARANCE", None)
    if not known:
        raise ConfigError(f"--appearance '{appearance}': this build's synthetic world has no "
                          "appearances (leave the option out)")
    if hasattr(synth, "get_appearance"):
        synth.get_appearance(appearance, where="--appearance")
    if appearance not in known:
        raise ConfigError(f"--appearance: unknown appearance '{appearance}'"
                          f"{did_you_mean(appearance, known)}; allowed: {allowed_list(known)}")
    return appearance


def open_synthetic(name: str, *, seed: int = 0, appearance: str | None = None,
                   duration_s: float | None = None):
    """The synthetic sequence ``name`` with ``appearance`` (passed on only when given: None
    builds the world's default)."""
    from mrsim.data.sources import synthetic_sequence

    check_appearance(appearance)
    extra = {} if appearance is None else {"appearance": appearance}
    return synthetic_sequence(name, seed=seed, duration_s=duration_s, **extra)


def open_real(path: str | os.PathLike, ground_truth: str | os.PathLike | None = None):
    """A real ASL folder; one that holds no cam0 frame is a one-line error."""
    from mrsim.data.euroc import EurocSequence

    sequence = EurocSequence(path, ground_truth=ground_truth)
    if not getattr(sequence, "images_present", True):
        raise DatasetError(f"{path}: no cam0 frames (cam0/data/ holds no PNG), nothing to measure")
    return sequence


def build_report(sequences=DEFAULT_SEQUENCES, real=(), *, ground_truths=(),
                 appearance: str | None = None, frames: int = 40, seed: int = 0,
                 duration_s: float | None = None, static_windows: int = 24,
                 moving_windows: int = 12) -> RealismReport:
    """Measure the synthetic ``sequences`` and the ``real`` ASL folders (``ground_truths[i]``,
    when given, is the ground-truth file of ``real[i]``)."""
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise ConfigError(f"--frames must be a positive whole number, got {frames!r}")
    if len(ground_truths) > len(real):
        raise ConfigError(f"{len(ground_truths)} ground-truth files for {len(real)} real "
                          "folders: give at most one per --real folder, in the same order")
    shown_appearance = check_appearance(appearance)
    opened = [(SYNTHETIC, open_synthetic(name, seed=seed, appearance=appearance,
                                         duration_s=duration_s)) for name in sequences]
    gts = list(ground_truths) + [None] * (len(real) - len(ground_truths))
    opened += [(REAL, open_real(path, gt)) for path, gt in zip(real, gts)]
    names = _unique_names([seq.name for _, seq in opened])
    measured = tuple(
        measure_sequence(seq, kind, frames=frames, static_windows=static_windows,
                         moving_windows=moving_windows, name=name)
        for (kind, seq), name in zip(opened, names))
    return RealismReport(sources=measured, appearance=shown_appearance)


def _unique_names(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return out
