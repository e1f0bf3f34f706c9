"""The results folder of a sweep: atomic per-run records and the tables built from them.

Layout of ``DIR``::

    sweep.json                 the sweep definition and its fingerprint (the runs it holds)
    results.csv, results.parquet   one row per finished run of the sweep (rebuilt atomically)
    runs/<hash>/summary.json   a finished run (with run.json and the run's own files; run.json
                               records the digests of the vocabulary and weights it used)
    runs/<hash>/error.txt      a failed run (no summary.json: it runs again next time)
    runs/.stage-<hash>-*/      a run in progress; left over only by a killed sweep

A run is written into its stage folder, then the whole folder is renamed to ``runs/<hash>``
(``os.rename`` is atomic), so ``runs/<hash>/summary.json`` exists only for complete runs and a
SIGKILL at any moment loses at most the runs in progress.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import shutil
import uuid
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mrsim.atomic import atomic_path, atomic_write_text
from mrsim.errors import MrsimError
from mrsim.results import RobotSummary, RunSummary, field_name

SUMMARY = "summary.json"
RECORD = "run.json"
ERROR = "error.txt"
STAGE_PREFIX = ".stage-"


def write_json(path: str | os.PathLike, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


@dataclass(frozen=True)
class RunRecord:
    """A finished run as stored: its id, its sweep point, and its summary.

    ``summary`` is the file's content as read (every key becomes a column of results.csv);
    :attr:`result` is the same summary as a typed :class:`~mrsim.results.RunSummary`, which
    is what the code reads its figures from.
    """

    run_id: str
    point: dict
    label: str
    summary: dict
    scenario: dict
    loop_counts: dict | None = None  # accepted loops by kind, from loops.csv when it exists

    @property
    def result(self) -> RunSummary:
        return RunSummary.from_dict(self.summary)


def _assets_in(run_dir: Path) -> dict | None:
    try:
        return json.loads((run_dir / RECORD).read_text()).get("assets")
    except (OSError, ValueError):
        return None


def count_loops(path: Path) -> dict | None:
    """Accepted intra- and inter-robot loops in a run's ``loops.csv`` (None if there is none)."""
    import csv

    if not path.is_file():
        return None
    counts = {"loops_intra": 0, "loops_inter": 0}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row.get("accepted") == "1" and f"loops_{row.get('kind')}" in counts:
                counts[f"loops_{row['kind']}"] += 1
    return counts


class RunStore:
    """One sweep's results folder."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.runs_dir = self.root / "runs"

    # --- life cycle ---------------------------------------------------------------------

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold ``DIR/.lock`` for the sweep's duration (the kernel drops it if we are killed)."""
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        with open(self.root / ".lock", "a") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise MrsimError(f"another sweep is writing into {self.root} (its lock is held)") from None
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    def clean_stages(self) -> int:
        """Remove stage folders left by a killed sweep (call while holding the lock)."""
        stale = [p for p in self.runs_dir.glob(f"{STAGE_PREFIX}*") if p.is_dir()]
        for p in stale:
            shutil.rmtree(p, ignore_errors=True)
        return len(stale)

    def check_sweep(self, definition: Mapping[str, Any], fingerprint: str, *, force: bool) -> None:
        """Refuse a folder that holds a different sweep unless ``force``; then record this one."""
        path = self.root / "sweep.json"
        if path.is_file() and not force:
            try:
                old = json.loads(path.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("fingerprint") != fingerprint:
                raise MrsimError(
                    f"{self.root} holds a different sweep ('{old.get('name', '?')}', "
                    f"{old.get('n_runs', '?')} runs); use another --out or --force to reuse it"
                )
        elif not path.is_file() and not force and self._foreign_content():
            raise MrsimError(
                f"{self.root} is not empty and holds no sweep.json; use another --out or --force"
            )
        write_json(path, {**definition, "fingerprint": fingerprint})

    def _foreign_content(self) -> bool:
        own = {"runs", ".lock"}
        return any(p.name not in own for p in self.root.iterdir())

    # --- runs ---------------------------------------------------------------------------

    def run_dir(self, run_id: str) -> Path:
        return self.runs_dir / run_id

    def is_finished(self, run_id: str, assets: Mapping[str, Any] | None = None) -> bool:
        """The run finished; with ``assets``, also with exactly these recorded assets (a run
        recorded without them, or with others, is stale)."""
        d = self.run_dir(run_id)
        if not (d / SUMMARY).is_file():
            return False
        return assets is None or self.recorded_assets(run_id) == dict(assets)

    def recorded_assets(self, run_id: str) -> dict | None:
        return _assets_in(self.run_dir(run_id))

    def new_stage(self, run_id: str) -> Path:
        stage = self.runs_dir / f"{STAGE_PREFIX}{run_id}-{uuid.uuid4().hex[:8]}"
        stage.mkdir(parents=True)
        return stage

    def commit(self, stage: Path, run_id: str) -> Path:
        """Move a complete stage folder into place, replacing an earlier failed attempt or a
        stale run (other assets); a run finished meanwhile with the same assets is kept. The
        old folder is renamed away before the new one takes its place, so a crash in between
        leaves the old run in a stage folder (cleaned next time), never a half-written one."""
        final = self.run_dir(run_id)
        if final.exists():
            new_assets = _assets_in(stage)
            if (final / SUMMARY).is_file() and self.recorded_assets(run_id) == new_assets:
                shutil.rmtree(stage, ignore_errors=True)  # finished meanwhile: keep the first
                return final
            old = self.runs_dir / f"{STAGE_PREFIX}{run_id}-old-{uuid.uuid4().hex[:8]}"
            os.rename(final, old)
            os.rename(stage, final)
            shutil.rmtree(old, ignore_errors=True)
            return final
        os.rename(stage, final)
        return final

    def read(self, run_id: str) -> RunRecord:
        d = self.run_dir(run_id)
        summary = json.loads((d / SUMMARY).read_text())
        record = json.loads((d / RECORD).read_text()) if (d / RECORD).is_file() else {}
        return RunRecord(
            run_id=run_id, point=record.get("point", {}), label=record.get("label", ""),
            summary=summary, scenario=record.get("scenario", {}),
            loop_counts=count_loops(d / "loops.csv"),
        )

    def error(self, run_id: str) -> str | None:
        p = self.run_dir(run_id) / ERROR
        return p.read_text() if p.is_file() else None

    # --- tables -------------------------------------------------------------------------

    def write_results(self, rows: list[dict]) -> list[Path]:
        """``results.csv`` (and ``results.parquet`` when pyarrow is installed), atomically."""
        import pandas as pd

        df = pd.DataFrame(rows, columns=result_columns(rows))
        written = [self.root / "results.csv"]
        atomic_write_text(written[0], df.to_csv(index=False))
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            return written
        written.append(self.root / "results.parquet")
        with atomic_path(written[1]) as tmp:
            df.to_parquet(tmp, index=False)
        return written


def labels(df):
    """The ``label`` column as text ('' where a run has none; CSV reads those as NaN)."""
    import pandas as pd

    if "label" not in df:
        return pd.Series([""] * len(df), index=df.index, dtype=object)
    col = df["label"].astype(object)
    return col.where(col.notna(), "").astype(str)


def read_results(root: str | os.PathLike):
    """The results table of a sweep folder as a DataFrame."""
    import pandas as pd

    path = Path(root) / "results.csv"
    if not path.is_file():
        raise MrsimError(f"no results.csv in {root} (run `mrsim sweep SWEEP.yaml --out {root}`)")
    return pd.read_csv(path)


# --- one row per run (pure) --------------------------------------------------------------


@dataclass(frozen=True)
class ResultColumns:
    """The columns of results.csv that tables and figures read: summary fields (checked
    against the typed records) and the ones :func:`result_row` derives."""

    scenario: str = field_name(RunSummary, "scenario")
    descriptor: str = field_name(RunSummary, "descriptor")
    keyframe_rate_hz: str = field_name(RunSummary, "keyframe_rate_hz")
    seed: str = field_name(RunSummary, "seed")
    ate_rmse_m_joint: str = field_name(RunSummary, "ate_rmse_m_joint")
    ate_rmse_m_joint_online: str = field_name(RunSummary, "ate_rmse_m_joint_online")
    ate_rmse_m_joint_odom: str = field_name(RunSummary, "ate_rmse_m_joint_odom")
    uplink_kbps: str = field_name(RobotSummary, "uplink_kbps")  # the mean over robots
    label: str = "label"
    link_rate_bps: str = "link_rate_bps"  # the uplink spec's capacity
    loss: str = "loss"  # the sweep's loss axis
    delivered_ratio: str = "delivered_ratio"  # keyframes delivered / made, all robots


COLUMNS = ResultColumns()

ROBOT_SUMS = ("keyframes", "keyframes_delivered", "uplink_bytes", "downlink_bytes",
              "loops_intra", "loops_inter", "loops_rejected", "loops_false")
LEADING = ("run", "label", "scenario", "descriptor", "uplink", "link_rate_bps", "loss",
           "keyframe_rate_hz", "seed")


def result_row(record: RunRecord) -> dict[str, Any]:
    """Flatten one run: its sweep values, its resolved settings and every summary metric.

    Per-robot metrics appear as ``<robot>.<metric>``; ``uplink_kbps`` is the mean over robots
    (the per-robot figure the paper reports), counts are summed over robots unless the summary
    has its own total, accepted intra/inter loops are counted in ``loops.csv`` (an inter-robot
    loop involves two robots and may be counted by both), and the delivery latency is the mean
    weighted by delivered keyframes.
    """
    s, sc = record.result, record.scenario
    row: dict[str, Any] = {"run": record.run_id, "label": record.label}
    for key, value in record.point.items():
        row[key] = _cell(value)
    network = sc.get("network", {})
    uplink = network.get("uplink", "")
    row.update({
        "scenario": _first(s.scenario, sc.get("name", "")),
        "descriptor": _first(s.descriptor, sc.get("descriptor", "")),
        "uplink": uplink,
        "link_rate_bps": link_rate_bps(uplink),
        "loss": float(record.point.get("loss", 0.0)),
        "keyframe_rate_hz": _first(s.keyframe_rate_hz, sc.get("keyframes", {}).get("rate_hz")),
        "seed": _first(s.seed, sc.get("seed")),
        "send_policy": sc.get("send", {}).get("policy"),
        "features_window": sc.get("features", {}).get("window"),
        "features_extra": sc.get("features", {}).get("extra"),
    })
    # every key of the file is a column (a summary is flattened as stored, not re-typed)
    for key, value in _flat(record.summary):
        if key not in row and key != "robots":
            row[key] = value
    row["n_robots"] = len(s.robots)
    for r, stored in zip(s.robots, record.summary.get("robots") or []):
        for key, value in _flat(stored):
            if key != "name":
                row[f"{r.name or '?'}.{key}"] = value
    for key, value in _robot_aggregates(s.robots).items():
        if row.get(key) is None:  # the summary's own total wins
            row[key] = value
    row.update(record.loop_counts or {})
    return row


def _first(value: Any, fallback: Any) -> Any:
    return fallback if value is None else value


def _robot_aggregates(robots: Iterable[RobotSummary]) -> dict[str, Any]:
    robots = list(robots)
    out: dict[str, Any] = {}
    for key in ROBOT_SUMS:
        vals = [v for r in robots if _is_number(v := getattr(r, key))]
        out[key] = sum(vals) if vals else None
    kbps = [r.uplink_kbps for r in robots if _is_number(r.uplink_kbps)]
    out["uplink_kbps"] = sum(kbps) / len(kbps) if kbps else None
    out["uplink_kbps_total"] = sum(kbps) if kbps else None
    ate = [r.ate_rmse_m for r in robots if _is_number(r.ate_rmse_m)]
    out["ate_rmse_m_robot_mean"] = sum(ate) / len(ate) if ate else None
    kf, got = out.get("keyframes"), out.get("keyframes_delivered")
    out["delivered_ratio"] = got / kf if kf else None
    pairs = [(r.mean_delivery_latency_s, r.keyframes_delivered or 0) for r in robots
             if _is_number(r.mean_delivery_latency_s)]
    weight = sum(w for _, w in pairs)
    out["mean_delivery_latency_s"] = (
        sum(v * w for v, w in pairs) / weight if weight else (pairs[0][0] if pairs else None)
    )
    return out


def result_columns(rows: Iterable[dict]) -> list[str]:
    """Leading identification columns first, then every other column in first-seen order."""
    seen = list(dict.fromkeys(k for row in rows for k in row))
    if not seen:  # no finished run yet: a header only
        return list(LEADING)
    lead = [c for c in LEADING if c in seen]
    return lead + [c for c in seen if c not in lead]


def link_rate_bps(spec: str) -> float:
    """The capacity of a link spec in bit/s: ``inf`` for unlimited, ``nan`` when it has no
    single rate (a capacity trace, a path-loss model) or cannot be parsed."""
    from netmodels import parse_link
    from netmodels.errors import NetmodelsError

    try:
        link = parse_link(spec)
    except NetmodelsError:
        return math.nan
    if link.rate_bps is not None:
        return float(link.rate_bps)
    variable = getattr(link, "trace_path", None) or getattr(link, "pathloss", None)
    return math.nan if variable else math.inf


def _flat(d: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            yield from _flat(value, name + ".")
        elif isinstance(value, list) and key == "robots" and not prefix:
            yield name, value
        else:
            yield name, _cell(value)


def _cell(value: Any) -> Any:
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True)
    return value


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
