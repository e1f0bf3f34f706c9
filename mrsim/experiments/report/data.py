"""A run folder read back for the report: tables, and trajectories aligned for display.

Odometry is drawn after aligning each robot alone to its ground truth (each robot's odometry
frame is its own); the final estimate under ONE alignment of all robots together, as the joint
ATE measures it (so robots whose maps were never merged show up misplaced).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrsim.errors import MrsimError
from mrsim.results import RunSummary, read_summary

TRAJECTORY_KINDS = ("gt", "odom", "online", "final")


@dataclass(frozen=True, eq=False)
class RunData:
    run_dir: Path
    summary: RunSummary
    robots: tuple[str, ...]
    # robot -> kind -> (t_s, xyz) in the world frame (estimates aligned for display)
    trajectories: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = field(repr=False)
    messages: Any = field(repr=False)  # DataFrames; None when the file is missing
    loops: Any = field(repr=False)
    link_timeline: Any = field(repr=False)
    keyframes: Any = field(repr=False)


def _csv(path: Path):
    import pandas as pd

    if not path.is_file():
        return None
    try:
        return pd.read_csv(path)
    except pd.errors.EmptyDataError:
        return None


def _apply(R: np.ndarray, t: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    return xyz @ R.T + t


def load_run(run_dir: str | Path) -> RunData:
    """Read a run folder written by ``mrsim run`` (files missing from it are left out)."""
    from mrsim.data.tum import read_tum
    from mrsim.metrics import MetricsError, ate, joint_ate

    run_dir = Path(run_dir)
    path = run_dir / "summary.json"
    if not path.is_file():
        raise MrsimError(f"{run_dir}: no summary.json (not a finished run folder)")
    summary = read_summary(path)
    robots = tuple(r.name for r in summary.robots)
    raw: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}  # times from the gt start
    for name in robots:
        files = {k: run_dir / "trajectories" / f"{name}_{k}.tum" for k in TRAJECTORY_KINDS}
        kinds = {k: read_tum(p) for k, p in files.items() if p.is_file()}
        if "gt" in kinds:
            t0_ns = kinds["gt"].t_ns[0]
            raw[name] = {k: ((tr.t_ns - t0_ns) * 1e-9, tr.positions_xyz) for k, tr in kinds.items()}
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    for name, kinds in raw.items():
        out[name] = {"gt": kinds["gt"]}
        if "odom" in kinds:
            try:
                a = ate(*kinds["odom"], *kinds["gt"])
            except MetricsError:
                continue
            out[name]["odom"] = (kinds["odom"][0], _apply(a.R, a.t, kinds["odom"][1]))
    for kind in ("final", "online"):
        names = [n for n in out if kind in raw[n]]
        if not names:
            continue
        try:
            j = joint_ate([(raw[n][kind], raw[n]["gt"]) for n in names])
        except MetricsError:
            continue
        for n in names:
            out[n][kind] = (raw[n][kind][0], _apply(j.R, j.t, raw[n][kind][1]))
    return RunData(
        run_dir=run_dir, summary=summary, robots=robots, trajectories=out,
        messages=_csv(run_dir / "messages.csv"), loops=_csv(run_dir / "loops.csv"),
        link_timeline=_csv(run_dir / "link_timeline.csv"), keyframes=_csv(run_dir / "keyframes.csv"),
    )


def keyframe_positions(data: RunData) -> dict[tuple[str, int], np.ndarray]:
    """(robot, keyframe id) -> ground-truth position, from keyframes.csv."""
    kf = data.keyframes
    if kf is None:
        return {}
    xyz = kf[["gt_x", "gt_y", "gt_z"]].to_numpy(dtype=float)
    return {(str(r), int(k)): p for r, k, p in zip(kf["robot"], kf["kf_id"], xyz)}


def accepted_loops(data: RunData):
    """Accepted loops with their endpoints' ground-truth positions (``xa``, ``ya``, ``xb``, ``yb``)."""
    if data.loops is None or data.keyframes is None:
        return None
    loops = data.loops[data.loops["accepted"] == 1].copy()
    pos = keyframe_positions(data)
    ends = [(pos.get((str(a), int(ka))), pos.get((str(b), int(kb))))
            for a, ka, b, kb in zip(loops["robot_a"], loops["kf_a"], loops["robot_b"], loops["kf_b"])]
    keep = [pa is not None and pb is not None for pa, pb in ends]
    loops = loops[keep]
    ends = [e for e, k in zip(ends, keep) if k]
    loops["xa"], loops["ya"] = [p[0][0] for p in ends], [p[0][1] for p in ends]
    loops["xb"], loops["yb"] = [p[1][0] for p in ends], [p[1][1] for p in ends]
    return loops


def keyframe_latency_s(data: RunData, kind: str = "keyframe"):
    """Delivered messages of ``kind`` (keyframe or global) with ``latency_s`` from keyframe
    creation to delivery."""
    m = data.messages
    if m is None:
        return None
    m = m[(m["kind"] == kind) & m["t_delivered_s"].notna()].copy()
    start = m["t_sent_s"].astype(float)
    if data.keyframes is not None:
        made = {(str(r), int(k)): t for r, k, t in
                zip(data.keyframes["robot"], data.keyframes["kf_id"], data.keyframes["t_s"])}
        start = [made.get((str(r), int(i)), s) for r, i, s in zip(m["robot"], m["id"], start)]
    m["latency_s"] = m["t_delivered_s"].astype(float) - np.asarray(start, dtype=float)
    return m


def binned_rates(timeline, bin_s: float):
    """Per (robot, direction): offered and delivered kbit/s per time bin, from cumulative bytes."""
    import pandas as pd

    rows = []
    for (robot, direction), g in timeline.groupby(["robot", "direction"], sort=True):
        g = g.sort_values("t_s")
        t = g["t_s"].to_numpy(dtype=float)
        if len(t) < 2 or t[-1] <= t[0]:
            continue
        edges = np.arange(t[0], t[-1] + bin_s, bin_s)
        rec = {"robot": robot, "direction": direction, "t_s": (edges[:-1] + edges[1:]) / 2}
        for col in ("offered_bytes", "delivered_bytes", "dropped_bytes"):
            cum = np.interp(edges, t, g[col].to_numpy(dtype=float))
            rec[col.replace("_bytes", "_kbps")] = np.diff(cum) * 8 / 1000 / bin_s
        rows.append(pd.DataFrame(rec))
    return pd.concat(rows, ignore_index=True) if rows else None


def kind_table(summary: RunSummary) -> tuple[list[str], list[list]]:
    """Per robot and message kind: messages made / sent / delivered and kB sent (kinds that no
    robot used are left out)."""
    from mrsim.recorder import MESSAGE_KINDS
    from mrsim.results import MessageCounts

    none = MessageCounts(0, 0, 0)
    robots = summary.robots
    counts = [r.messages_by_kind or {} for r in robots]
    kinds = [k for k in MESSAGE_KINDS if any(c.get(k, none).made for c in counts)]
    rows = []
    for r, by_kind in zip(robots, counts):
        for k in kinds:
            c = by_kind.get(k, none)
            rows.append([r.name or "?", k, c.made, c.sent, c.delivered,
                         (r.bytes_by_kind or {}).get(k, 0) / 1000])
    return ["robot", "kind", "made", "sent", "delivered", "kB sent"], rows
