"""What a run produces, as typed records: the summary, the figures per robot, the loops.

:class:`RunSummary` is ``summary.json``: ``summary.to_dict()`` is exactly what the file holds
(keys in the file's order), and ``RunSummary.from_dict(json.load(f))`` reads one back. Every
consumer (the printed table, the sweep's results table, the report) reads attributes of these
records, never string keys of a dict. :class:`RunResult` is what
:func:`mrsim.run_scenario` returns: the summary plus the run's trajectories and loops.

Reading back is lenient: a summary written by an older mrsim lacks the fields added since, and
those read as ``None``; keys this version does not know are kept in ``extra`` and written
again by ``to_dict()``, so nothing read is lost.

This module imports only numpy and the standard library: the runner, the evaluation, the
outputs and the experiments all depend on it, and it on none of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

TRAJECTORY_KINDS = ("gt", "odom", "online", "final")


def _load(fn: Callable[[Any], Any]) -> dict:
    return {"load": fn}


def _mapping(fn: Callable[[Any], Any]) -> Callable[[Mapping], dict]:
    return lambda d: {str(k): fn(v) for k, v in d.items()}


def _plain(value: Any) -> Any:
    """JSON-ready: records to dicts, tuples to lists, mappings to dicts."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return value.to_dict()
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


class _Record:
    """``to_dict``/``from_dict`` over a frozen dataclass's fields, in field order.

    A field's metadata may carry ``load`` (how to read it back from JSON) and ``omit_none``
    (left out of the dict when None, as summary.json does for per-robot exchange figures).
    A record with an ``extra`` field keeps unknown keys there.
    """

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "extra" or (value is None and f.metadata.get("omit_none")):
                continue
            out[f.name] = _plain(value)
        out.update(_plain(getattr(self, "extra", {})))
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]):
        names = {f.name for f in dataclasses.fields(cls)}
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name == "extra":
                continue
            value = data.get(f.name)
            load = f.metadata.get("load")
            kwargs[f.name] = load(value) if load is not None and value is not None else value
        if "extra" in names:
            kwargs["extra"] = {k: v for k, v in data.items() if k not in names}
        return cls(**kwargs)

    def with_extra(self, **items: Any):
        """A copy with ``items`` added to ``extra`` (figures a variant of the run adds, e.g.
        a decentralised team's mesh figures); they are written after the standard keys."""
        return dataclasses.replace(self, extra={**self.extra, **items})


@dataclass(frozen=True)
class MessageCounts(_Record):
    """Messages of one kind of one robot: made, handed to the link, delivered."""

    made: int
    sent: int
    delivered: int


@dataclass(frozen=True)
class RobotSummary(_Record):
    """One robot's figures (an entry of ``summary.json``'s ``robots``)."""

    name: str
    sequence: str
    source: str
    duration_s: float
    ate_rmse_m: float  # final, SE3-aligned to ground truth
    ate_rmse_m_online: float
    ate_rmse_m_odom: float
    rpe_trans_rmse_m: float | None  # over 1 m of path; None when the path is shorter
    rpe_rot_rmse_deg: float | None
    keyframes: int
    keyframes_sent: int
    keyframes_delivered: int
    keyframes_dropped_by_sender: int
    keyframes_lost: int
    uplink_bytes: int  # payload handed to the uplink
    uplink_wire_bytes: int  # with headers, over the link by the end
    uplink_kbps: float  # wire bytes over the robot's active time
    uplink_active_s: float
    uplink_retransmitted_bytes: int
    downlink_bytes: int
    corrections_received: int
    loops_intra: int
    loops_inter: int
    loops_rejected: int
    loops_false: int
    mean_delivery_latency_s: float | None  # None: no keyframe delivered
    bytes_by_kind: Mapping[str, int]
    messages_by_kind: Mapping[str, MessageCounts] = field(
        metadata=_load(_mapping(MessageCounts.from_dict)))
    keyframe_bytes_mean: float | None
    bits_per_feature: float | None
    exchange: Mapping[str, Any] | None = field(metadata={"omit_none": True})  # strategy figures
    extra: Mapping[str, Any] = field(default_factory=dict, repr=False)


@dataclass(frozen=True)
class ExchangeSummary(_Record):
    """How keyframes were exchanged, and the server side's figures of the strategy."""

    strategy: str
    compression: str
    verify_budget: int
    verifications_refused_by_budget: int
    late_keyframes: int
    extra: Mapping[str, Any] = field(default_factory=dict)  # two-stage: the server's figures


@dataclass(frozen=True)
class RunSummary(_Record):
    """A run's ``summary.json`` (see docs/ARCHITECTURE.md, "What a run writes")."""

    scenario: str
    descriptor: str
    descriptor_bits: int
    link: Mapping[str, Any]  # the parsed uplink spec (netmodels' LinkSpec.to_dict() + "spec")
    downlink: Mapping[str, Any]
    send_policy: str
    keyframe_policy: str
    keyframe_rate_hz: float
    seed: int
    config_hash: str
    dataset_source: str  # euroc | synthetic | mixed
    dataset_origins: tuple[str, ...] = field(metadata=_load(tuple))
    sim_duration_s: float
    wall_s: float
    ate_rmse_m_joint: float  # final poses, one SE3 alignment over all robots
    ate_rmse_m_joint_odom: float  # raw odometry, each robot in its own frame
    ate_rmse_m_joint_odom_known_start: float  # odometry placed at the true start poses
    ate_rmse_m_joint_online: float  # online poses placed at the true start poses
    map_groups: int
    loops_accepted: int
    loops_true: int
    loops_false: int
    loops_rejected: int
    decode_errors: int
    robot_decode_errors: int
    exchange: ExchangeSummary = field(metadata=_load(ExchangeSummary.from_dict))
    optimisations: int
    robots: tuple[RobotSummary, ...] = field(
        metadata=_load(lambda rs: tuple(RobotSummary.from_dict(r) for r in rs)))
    extra: Mapping[str, Any] = field(default_factory=dict, repr=False)

    @property
    def uplink_spec(self) -> str:
        """The uplink spec as written (``128kbps,50ms``), '' when unknown."""
        if isinstance(self.link, str):  # a summary from before the spec was parsed
            return self.link
        return str((self.link or {}).get("spec") or "")

    @property
    def uplink_rate_bps(self) -> float | None:
        """The uplink's capacity in bit/s; None when unlimited or unknown."""
        rate = self.link.get("rate_bps") if isinstance(self.link, Mapping) else None
        return None if rate is None else float(rate)

    def robot(self, name: str) -> RobotSummary:
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(f"no robot {name!r} in this run (robots: "
                       f"{', '.join(r.name for r in self.robots)})")


@dataclass(frozen=True)
class Loop:
    """One loop candidate the server verified (a row of ``loops.csv``), as it ended the run."""

    t_s: float  # simulation time of the verification
    robot_a: str  # the candidate (older) keyframe's robot
    kf_a: int
    robot_b: str  # the query keyframe's robot
    kf_b: int
    kind: str  # intra | inter
    inliers: int
    accepted: bool
    reason: str
    true_loop: bool
    score: float  # place-recognition (BoW L1) score of the candidate

    @classmethod
    def from_record(cls, rec) -> Loop:
        """From a :class:`mrsim.recorder.LoopRecord` (which PCM may still change in a run)."""
        return cls(float(rec.t_s), rec.robot_a, int(rec.kf_a), rec.robot_b, int(rec.kf_b),
                   rec.kind, int(rec.inliers), bool(rec.accepted), rec.reason,
                   bool(rec.true_loop), float(rec.score))


@dataclass(frozen=True, eq=False)
class Trajectories:
    """One robot's trajectories, all at its replayed frame times (``t_s``, dataset seconds):
    4x4 poses ``T_frame_body`` per frame: ground truth (world), odometry and online (the
    robot's odometry frame), final (the server's merged map frame)."""

    t_s: np.ndarray
    gt: np.ndarray
    odom: np.ndarray
    online: np.ndarray
    final: np.ndarray

    def kind(self, kind: str) -> np.ndarray:
        if kind not in TRAJECTORY_KINDS:
            raise KeyError(f"trajectory kind {kind!r}: one of {', '.join(TRAJECTORY_KINDS)}")
        return getattr(self, kind)


@dataclass(frozen=True, eq=False)
class RunResult:
    """What :func:`mrsim.run_scenario` returns.

    ``summary`` is ``summary.json`` as a typed record; ``trajectories`` maps robot name to its
    :class:`Trajectories`; ``loops`` are every verified loop candidate; ``out_dir`` is where
    the files were written (None when the run wrote none); ``recorder`` holds the raw
    per-message and per-keyframe records the CSV files are made from.
    """

    summary: RunSummary
    trajectories: Mapping[str, Trajectories] = field(default_factory=dict, repr=False)
    loops: tuple[Loop, ...] = field(default=(), repr=False)
    out_dir: Path | None = None
    recorder: Any = field(default=None, repr=False)  # mrsim.recorder.Recorder

    def to_dict(self) -> dict[str, Any]:
        """``summary.json``."""
        return self.summary.to_dict()


def field_name(cls: type, name: str) -> str:
    """``name``, checked to be a field of the typed record ``cls``: the results-table columns
    that tables and figures read are declared through this, so renaming a field fails at
    import, not in a figure that silently comes out empty."""
    if name not in {f.name for f in dataclasses.fields(cls)}:
        raise KeyError(f"{cls.__name__} has no field {name!r}")
    return name


def read_summary(path: str | Path) -> RunSummary:
    """A ``summary.json`` (or the run folder holding one) as a :class:`RunSummary`."""
    import json

    from mrsim.errors import DatasetError

    p = Path(path)
    p = p / "summary.json" if p.is_dir() else p
    try:
        data = json.loads(p.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{p}: no such file (not a finished run folder)") from None
    except ValueError as exc:
        raise DatasetError(f"{p}: not valid JSON ({exc})") from None
    if not isinstance(data, Mapping):
        raise DatasetError(f"{p}: expected a JSON object, found {type(data).__name__}")
    return RunSummary.from_dict(data)
