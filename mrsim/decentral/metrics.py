"""What a decentralised run reports beyond a centralised one (``summary.json`` "decentral").

- Per robot, over time (``beliefs.csv``, a row per robot per second): its component, its
  optimiser, the keyframes and loops it holds, and the error of what it believes about the
  team *now*: where each robot of its map (the latest result it applied) is, i.e. that robot's
  newest keyframe the believer holds, placed by the result, against where it truly was. All of
  a believer's samples share one SE3 alignment to ground truth (as a single robot's online
  ATE); ``team_ate_m`` in the summary is the RMSE over all of them. A robot with no result yet
  believes in its own odometry alone.
- Per robot: bytes it transmitted (own and relayed hop by hop, from the links' counters), of
  which relayed for others (hops of others' messages) and forwarded (others' globals and loops
  it gossiped on), the team ATE over the run and at the end.
- Loops: from verification to each robot holding it; latency to *every* robot (None for a loop
  some robot never learnt).
"""

from __future__ import annotations

import numpy as np


def _team_points(sample, states) -> tuple[np.ndarray, np.ndarray]:
    """Where the believer thinks each robot of its map is now (that robot's newest keyframe
    it holds, placed by the latest result), and where that keyframe truly was."""
    est, gt = [], []
    for j, T_self0_odom in sorted(sample.team.items()):
        s = states[j]
        k = sample.globals_held[j] - 1  # its own too: admitted as made
        if k < 0 or k not in s.kf_frame_pos:
            continue
        pos = s.kf_frame_pos[k]
        est.append((T_self0_odom @ s.T_odom_body[pos])[:3, 3])
        gt.append(s.T_world_body_gt[pos][:3, 3])
    return np.array(est).reshape(-1, 3), np.array(gt).reshape(-1, 3)


def team_errors(samples, states) -> list[float | None]:
    """Per sample of one believer: the RMSE of its team positions, under ONE SE3 alignment of
    all its samples to ground truth (as the online ATE of a single robot); None for a sample
    with no position, or all None with fewer than 3 positions over the run."""
    from mrsim.metrics import umeyama_alignment

    pts = [_team_points(b, states) for b in samples]
    est = np.vstack([e for e, _ in pts])
    gt = np.vstack([g for _, g in pts])
    if len(est) < 3:
        return [None] * len(samples)
    R, t, _ = umeyama_alignment(est, gt)
    out = []
    for e, g in pts:
        err = e @ R.T + t - g
        out.append(float(np.sqrt((err ** 2).sum(axis=1).mean())) if len(e) else None)
    return out


def belief_rows(sim) -> list[dict]:
    names = [s.name for s in sim.states]
    by_robot: dict[int, list] = {}
    for b in sim.beliefs:
        by_robot.setdefault(b.robot, []).append(b)
    errors = {r: iter(team_errors(bs, sim.states)) for r, bs in by_robot.items()}
    rows = []
    for b in sim.beliefs:
        rows.append({"t_s": b.t_s, "robot": names[b.robot],
                     "component": " ".join(names[r] for r in b.component),
                     "optimiser": names[b.optimiser],
                     "keyframes_held": int(sum(b.globals_held)), "loops_held": b.loops_held,
                     "robots_in_map": len(b.team), "team_ate_m": next(errors[b.robot])})
    return rows


def team_ate_m(rows: list[dict]) -> float | None:
    """RMSE over every team position a robot believed during the run (its rows)."""
    e = [r["team_ate_m"] for r in rows if r["team_ate_m"] is not None]
    n = [r["robots_in_map"] for r in rows if r["team_ate_m"] is not None]
    if not e:
        return None
    return float(np.sqrt(np.average(np.square(e), weights=n)))


def loop_latencies(sim) -> list[dict]:
    from mrsim.decentral.wire import LoopMessage

    names = [s.name for s in sim.states]
    out = []
    for v, seq, data in sim.loop_keys:
        lm = LoopMessage.decode(data)
        known = sim.knowledge.get((v, seq), {})
        t0 = lm.t_detected_s
        all_known = len(known) == len(names)
        out.append({"verifier": names[v], "seq": seq, "robot_a": names[lm.robot_a],
                    "kf_a": lm.kf_a, "robot_b": names[lm.robot_b], "kf_b": lm.kf_b,
                    "t_detected_s": t0, "robots_knowing": len(known),
                    "latency_all_s": max(known.values()) - t0 if all_known else None})
    return out


def _stats(x: list) -> dict:
    x = [v for v in x if v is not None]
    if not x:
        return {"mean": None, "median": None, "max": None}
    return {"mean": float(np.mean(x)), "median": float(np.median(x)), "max": float(np.max(x))}


def decentral_summary(sim, beliefs: list[dict], loops: list[dict]) -> dict:
    mesh = sim.mesh
    names = [s.name for s in sim.states]
    robots = []
    kf_t = {(k.robot, k.kf_id): k.t_s for k in sim.recorder.keyframes}
    for i, (s, a) in enumerate(zip(sim.states, sim.agents)):
        mine = [m for m in sim.recorder.messages if m.robot == s.name and m.t_sent_s is not None]
        own = sum(m.size_bytes for m in mine)
        forwarded = sum(m.size_bytes for m in mine if m.kind == "relay")
        sent = mesh.bytes_transmitted(i)
        team = [b["team_ate_m"] for b in beliefs if b["robot"] == s.name]
        n_kf = len(s.kf_frame_pos)
        firsts = [sim.first_known[(i, k)] - kf_t[(s.name, k)]
                  for k in range(n_kf) if (i, k) in sim.first_known]
        robots.append({
            "name": s.name,
            "bytes_sent": sent,
            "bytes_originated": own,
            "bytes_relayed": sent - own,
            "bytes_forwarded": forwarded,
            "team_ate_m": team_ate_m([b for b in beliefs if b["robot"] == s.name]),
            "team_ate_m_final": team[-1] if team else None,
            "robots_in_map_final": next((b["robots_in_map"] for b in reversed(beliefs)
                                         if b["robot"] == s.name), 1),
            "keyframes_shared": len(firsts),
            "keyframe_first_peer_latency_s": _stats(firsts)["mean"],
        })
    lat = [x["latency_all_s"] for x in loops]
    return {
        "architecture": "decentralised",
        "range_m": mesh.range_m,
        "contacts": len(mesh.contacts),
        "component_changes": len(mesh.component_log) - 1,
        "messages_without_route": mesh.no_route,
        "loops_shared": len(loops),
        "loops_known_by_all": sum(x is not None for x in lat),
        "loop_latency_all_s": _stats(lat),
        "warnings": list(sim.warnings),
        "robots": robots,
        "robot_names": names,
    }
