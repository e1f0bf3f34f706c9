"""Write a run's files (docs/ARCHITECTURE.md, "What a run writes"), each atomically;
summary.json last, so that its presence marks a finished run."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

from mrsim.atomic import atomic_write_text
from mrsim.errors import ConfigError
from mrsim.recorder import Recorder
from mrsim.results import TRAJECTORY_KINDS, Loop, RunResult, RunSummary


def _csv_text(header: list[str], rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def _num(x, fmt="{:.6f}") -> str:
    return "" if x is None else fmt.format(x)


def check_out_dir(out_dir: str | Path) -> Path:
    """``out_dir`` if a run can make it its folder, else a :class:`ConfigError` naming it: it
    is called before any work is done, so a bad ``--out`` costs no simulation. Nothing is
    created here (write_run makes the folder at the end)."""
    out = Path(out_dir)
    existing = next(p for p in (out, *out.parents) if p.exists() or p == p.parent)
    if not existing.is_dir():
        what = "is a file" if existing == out else f"is below {existing}, which is a file"
        raise ConfigError(f"--out {out_dir}: {what}, not a folder; give a folder path "
                          f"(it is created if missing)")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {out_dir}: {existing} is not writable")
    return out


def write_tables(out_dir: Path, rec: Recorder, loops: tuple[Loop, ...]) -> None:
    atomic_write_text(out_dir / "messages.csv", _csv_text(
        ["robot", "kind", "id", "size_bytes", "t_sent_s", "t_delivered_s", "outcome"],
        ([m.robot, m.kind, m.id, m.size_bytes, _num(m.t_sent_s), _num(m.t_delivered_s), m.outcome]
         for m in rec.messages)))
    atomic_write_text(out_dir / "loops.csv", _csv_text(
        ["t_s", "robot_a", "kf_a", "robot_b", "kf_b", "kind", "inliers", "accepted", "reason",
         "true_loop", "score"],
        ([_num(lp.t_s), lp.robot_a, lp.kf_a, lp.robot_b, lp.kf_b, lp.kind, lp.inliers,
          int(lp.accepted), lp.reason, int(lp.true_loop), f"{lp.score:.4f}"] for lp in loops)))
    atomic_write_text(out_dir / "link_timeline.csv", _csv_text(
        ["robot", "direction", "t_s", "queue_bytes", "offered_bytes", "delivered_bytes",
         "dropped_bytes"],
        ([s.robot, s.direction, _num(s.t_s), s.queue_bytes, s.offered_bytes, s.delivered_bytes,
          s.dropped_bytes] for s in rec.link_samples)))
    atomic_write_text(out_dir / "keyframes.csv", _csv_text(
        ["robot", "kf_id", "frame_index", "t_s", "sent", "delivered", "gt_x", "gt_y", "gt_z"],
        ([k.robot, k.kf_id, k.frame_index, _num(k.t_s), int(k.sent), int(k.delivered),
          *(f"{v:.4f}" for v in k.gt_xyz)] for k in rec.keyframes)))


def write_trajectory(path: Path, t_s: np.ndarray, T: np.ndarray) -> None:
    from mrsim.data.tum import write_tum
    from mrsim.geometry import R_to_quat_xyzw

    path.parent.mkdir(parents=True, exist_ok=True)
    write_tum(path, t_s, T[:, :3, 3], R_to_quat_xyzw(T[:, :3, :3]))


def write_summary(out_dir: Path, summary: RunSummary) -> None:
    atomic_write_text(out_dir / "summary.json",
                      json.dumps(summary.to_dict(), indent=2, sort_keys=False) + "\n")


def write_run(out_dir: Path, sc, prepared, sim, result: RunResult) -> None:
    """Every file of a run; summary.json is written last, so its presence marks a finished run."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, tr in result.trajectories.items():
        for kind in TRAJECTORY_KINDS:
            write_trajectory(out_dir / "trajectories" / f"{name}_{kind}.tum", tr.t_s,
                             tr.kind(kind))
    write_tables(out_dir, sim.recorder, result.loops)
    atomic_write_text(out_dir / "scenario.json", json.dumps(sc.to_dict(), indent=2) + "\n")
    if sim.recorder.log:
        atomic_write_text(out_dir / "server.log", "\n".join(sim.recorder.log) + "\n")
    write_summary(out_dir, result.summary)


def summary_table(summary: RunSummary) -> str:
    """The short table ``mrsim run`` prints."""
    def f(x, fmt="{:.3f}"):
        return "-" if x is None else fmt.format(x)

    rows = [("robot", "sequence", "ATE final m", "online m", "odom m", "kf sent/deliv",
             "uplink kbit/s", "loops in/inter", "latency s")]
    for r in summary.robots:
        rows.append((r.name, r.sequence, f(r.ate_rmse_m), f(r.ate_rmse_m_online),
                     f(r.ate_rmse_m_odom), f"{r.keyframes_sent}/{r.keyframes_delivered}",
                     f(r.uplink_kbps, "{:.1f}"), f"{r.loops_intra}/{r.loops_inter}",
                     f(r.mean_delivery_latency_s)))
    widths = [max(len(str(row[i])) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(str(c).rjust(w) if i else str(c).ljust(w) for i, (c, w) in
                       enumerate(zip(row, widths))) for row in rows]
    lines.insert(1, "-" * len(lines[0]))
    s = summary
    lines.append(
        f"joint ATE: final {f(s.ate_rmse_m_joint)} m, online {f(s.ate_rmse_m_joint_online)} m, "
        f"odometry {f(s.ate_rmse_m_joint_odom)} m | loops accepted {s.loops_accepted} "
        f"({s.loops_false} false), rejected {s.loops_rejected} | {s.dataset_source} data, "
        f"sim {s.sim_duration_s:.1f} s in {s.wall_s:.1f} s wall")
    return "\n".join(lines)
