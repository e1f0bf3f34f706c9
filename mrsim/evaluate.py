"""From a finished simulation to its typed results (:mod:`mrsim.results`): trajectories,
the summary (``summary.json``) and the loops; pure numpy, via :mod:`mrsim.metrics`.

Trajectories per robot, all at the replayed frame times:
- ``gt``: ground truth (world frame);
- ``odom``: odometry alone, in the robot's own odometry frame;
- ``online``: what the robot knew in real time (odometry corrected by the latest correction it
  had received), in its own frame;
- ``final``: the server's final pose graph, keyframe corrections interpolated between keyframes,
  in the merged map frame (robots never merged stay in their own frame).

Joint ATEs use ONE SE3 alignment over all robots' poses together:
- ``ate_rmse_m_joint``: the final poses in the merged map (robots never merged into one map keep
  their own frames, and the joint error shows it);
- ``ate_rmse_m_joint_odom``: every robot's raw odometry in its own frame: what a team without
  map merging has;
- ``ate_rmse_m_joint_odom_known_start`` and ``ate_rmse_m_joint_online``: odometry and online poses
  placed in the world with each robot's TRUE start pose (drift only: a bound no real team without
  merging reaches, since the start poses are unknown).
"""

from __future__ import annotations

import time

import numpy as np

from mrsim.geometry import interpolate_T
from mrsim.results import (
    ExchangeSummary,
    Loop,
    MessageCounts,
    RobotSummary,
    RunResult,
    RunSummary,
    Trajectories,
)


def _final_trajectory(state, kf_poses: dict[int, np.ndarray]) -> np.ndarray:
    """Per frame: T_map_body = C(t) @ T_odom_body with C interpolated between keyframes."""
    if not kf_poses:
        return state.T_odom_body.copy()
    kfs = sorted(kf_poses)
    pos = np.array([state.kf_frame_pos[k] for k in kfs])
    t_kf = state.t_data_s[pos]
    C = np.stack([kf_poses[k] @ np.linalg.inv(state.T_odom_body[p]) for k, p in zip(kfs, pos)])
    t = np.clip(state.t_data_s, t_kf[0], t_kf[-1])
    return interpolate_T(t_kf, C, t) @ state.T_odom_body


def _ate(t, T, T_gt, align="se3"):
    from mrsim.metrics import ate

    return ate(t, T[:, :3, 3], t, T_gt[:, :3, 3], align=align).rmse_m


def _rpe(t, T, T_gt, delta_m: float = 1.0) -> tuple[float | None, float | None]:
    """Translational (m) / rotational (deg) RPE over 1 m of path (None when it is shorter)."""
    from mrsim.metrics import MetricsError, rpe

    try:
        r = rpe(t, T, t, T_gt, delta=delta_m, unit="m")
    except MetricsError:
        return None, None
    return r.trans_rmse_m, r.rot_rmse_deg


def _joint(items):
    from mrsim.metrics import joint_ate

    return joint_ate([((t, T[:, :3, 3]), (t, G[:, :3, 3])) for t, T, G in items]).rmse_m


def trajectories(sim) -> dict[str, Trajectories]:
    return {state.name: Trajectories(
        t_s=state.t_data_s, gt=state.T_world_body_gt, odom=state.T_odom_body,
        online=state.T_online_body,
        final=_final_trajectory(state, sim.final_kf_poses.get(r, {})),
    ) for r, state in enumerate(sim.states)}


def kind_accounting(messages, name: str) -> tuple[dict[str, int], dict[str, MessageCounts]]:
    """Per message kind of one robot: bytes sent (handed to the link) and message counts."""
    from mrsim.recorder import MESSAGE_KINDS

    sent = {k: 0 for k in MESSAGE_KINDS}
    counts = {k: [0, 0, 0] for k in MESSAGE_KINDS}  # made, sent, delivered
    for m in messages:
        if m.robot != name or m.kind not in sent:
            continue
        c = counts[m.kind]
        c[0] += 1
        if m.t_sent_s is not None:
            c[1] += 1
            sent[m.kind] += m.size_bytes
        c[2] += m.outcome == "delivered"
    return sent, {k: MessageCounts(*c) for k, c in counts.items()}


def _bits_per_feature(msgs) -> float | None:
    feats = sum(m.n_features for m in msgs if m.t_sent_s is not None)
    size = sum(m.size_bytes for m in msgs if m.t_sent_s is not None and m.n_features)
    return size * 8 / feats if feats else None


def _robot_summary(state, r, sim, traj: Trajectories, sc) -> RobotSummary:
    from mrsim.recorder import DOWNLINK_KINDS, UPLINK_KINDS

    rec = sim.recorder
    name = state.name
    exchange = sim.exchanges[r] if sim.exchanges else None
    primary = exchange.primary_kind if exchange is not None else "keyframe"
    mine = [m for m in rec.messages if m.robot == name]
    kf_msgs = [m for m in mine if m.kind == primary]
    delivered = [m for m in kf_msgs if m.outcome == "delivered"]
    kf_time = {k.kf_id: k.t_s for k in rec.keyframes if k.robot == name}
    lat = [m.t_delivered_s - kf_time[m.id] for m in delivered]
    up_msgs = [m for m in mine if m.kind in UPLINK_KINDS]
    down = [m for m in mine if m.kind in DOWNLINK_KINDS]
    bytes_by_kind, messages_by_kind = kind_accounting(mine, name)
    full_kfs = [m for m in mine if m.kind == "keyframe"]
    duration = float(state.t_data_s[-1] - state.t_data_s[0])
    up_stats = sim.uplinks[r].stats
    # bytes that went over the link by the end (a message still in flight then is not counted)
    wire = up_stats.wire_bytes_sent - up_stats.wire_bytes_in_flight
    # over the robot's active time: its replay, or longer while its link is still busy after it
    # with what it sent (delivered or lost: a lost message took its wire time too; counting
    # deliveries only put a last lost message's bytes outside the window, and a lossy 256 kbit/s
    # link then reported up to 267 kbit/s)
    # a mesh robot's radio carries everything it sends; a central robot's uplink its uplink kinds
    carried = mine if sc.architecture == "decentralised" else up_msgs
    ends = [m.t_resolved_s for m in carried if m.t_resolved_s is not None]
    ends.append(state.t_sim_s(len(state.frame_index) - 1))
    active = max(float(max(ends)) - state.start_offset_s, duration)
    loops = [lp for lp in rec.loops if name in (lp.robot_a, lp.robot_b)]
    acc = [lp for lp in loops if lp.accepted]
    t = traj.t_s
    rpe_trans_m, rpe_rot_deg = _rpe(t, traj.final, traj.gt)
    exchange_stats = exchange.stats() if exchange is not None else None
    return RobotSummary(
        name=name,
        sequence=state.sequence_name,
        source=sc.robots[r].source,
        duration_s=duration,
        ate_rmse_m=_ate(t, traj.final, traj.gt),
        ate_rmse_m_online=_ate(t, traj.online, traj.gt),
        ate_rmse_m_odom=_ate(t, traj.odom, traj.gt),
        rpe_trans_rmse_m=rpe_trans_m,
        rpe_rot_rmse_deg=rpe_rot_deg,
        keyframes=len(kf_time),
        keyframes_sent=sum(m.t_sent_s is not None for m in kf_msgs),
        keyframes_delivered=len(delivered),
        keyframes_dropped_by_sender=sum(m.outcome == "dropped-by-sender" for m in kf_msgs),
        keyframes_lost=sum(m.outcome == "lost" for m in kf_msgs),
        uplink_bytes=int(sum(m.size_bytes for m in up_msgs if m.t_sent_s is not None)),
        uplink_wire_bytes=int(wire),
        uplink_kbps=wire * 8 / 1000 / active if active > 0 else 0.0,
        uplink_active_s=active,
        uplink_retransmitted_bytes=int(up_stats.wire_bytes_retransmitted),
        downlink_bytes=int(sum(m.size_bytes for m in down if m.t_sent_s is not None)),
        corrections_received=int(state.corrections_applied),
        loops_intra=sum(lp.kind == "intra" and lp.robot_b == name for lp in acc),
        loops_inter=sum(lp.kind == "inter" for lp in acc),
        loops_rejected=sum(not lp.accepted and lp.robot_b == name for lp in loops),
        loops_false=sum(not lp.true_loop for lp in acc if lp.robot_b == name),
        mean_delivery_latency_s=float(np.mean(lat)) if lat else None,
        bytes_by_kind=bytes_by_kind,
        messages_by_kind=messages_by_kind,
        keyframe_bytes_mean=(float(np.mean([m.size_bytes for m in full_kfs]))
                             if full_kfs else None),
        bits_per_feature=_bits_per_feature(full_kfs),
        exchange=exchange_stats or None,  # left out of summary.json when a strategy has none
    )


def evaluate(sc, prepared, sim, wall0: float) -> RunResult:
    """The typed results of a finished simulation ``sim`` (``wall0``: ``perf_counter()`` at
    the run's start, for ``wall_s``)."""
    from mrsim.robot.odometry import odometry_frame

    traj = trajectories(sim)
    robots = tuple(_robot_summary(s, r, sim, traj[s.name], sc) for r, s in enumerate(sim.states))
    world = {s.name: odometry_frame(s.T_world_body_gt[0]) for s in sim.states}
    joint_final = [(tr.t_s, tr.final, tr.gt) for tr in traj.values()]
    joint_odom = [(tr.t_s, tr.odom, tr.gt) for tr in traj.values()]
    joint_odom_known = [(tr.t_s, world[n] @ tr.odom, tr.gt) for n, tr in traj.items()]
    joint_online = [(tr.t_s, world[n] @ tr.online, tr.gt) for n, tr in traj.items()]
    rec = sim.recorder
    acc = [lp for lp in rec.loops if lp.accepted]
    seq0 = prepared[0].sequence
    summary = RunSummary(
        scenario=sc.name,
        descriptor=sc.descriptor,
        descriptor_bits=_descriptor_bits(sc.descriptor),
        link=_link_dict(sc.network.uplink),
        downlink=_link_dict(sc.network.downlink),
        send_policy=sc.send.policy,
        keyframe_policy=sc.keyframes.policy,
        keyframe_rate_hz=sc.keyframes.rate_hz,
        seed=sc.seed,
        config_hash=sc.config_hash(),
        dataset_source=(seq0.source if len({p.sequence.source for p in prepared}) == 1
                        else "mixed"),
        dataset_origins=tuple(sorted({p.sequence.origin for p in prepared})),
        sim_duration_s=float(sim.end_s),
        wall_s=round(time.perf_counter() - wall0, 3),
        ate_rmse_m_joint=_joint(joint_final),
        ate_rmse_m_joint_odom=_joint(joint_odom),
        ate_rmse_m_joint_odom_known_start=_joint(joint_odom_known),
        ate_rmse_m_joint_online=_joint(joint_online),
        map_groups=len(sim.server.graph.groups()) if sim.server.state.keyframes else 0,
        loops_accepted=len(acc),
        loops_true=sum(lp.true_loop for lp in acc),
        loops_false=sum(not lp.true_loop for lp in acc),
        loops_rejected=sum(not lp.accepted for lp in rec.loops),
        decode_errors=rec.decode_errors,
        robot_decode_errors=rec.robot_decode_errors,
        exchange=_exchange_summary(sc, sim.server),
        optimisations=sim.server.state.optimisations,
        robots=robots,
    )
    return RunResult(summary=summary, trajectories=traj,
                     loops=tuple(Loop.from_record(lp) for lp in rec.loops), recorder=rec)


def _exchange_summary(sc, server) -> ExchangeSummary:
    return ExchangeSummary(
        strategy=sc.exchange.strategy, compression=sc.exchange.compression,
        verify_budget=sc.server.verify_budget,
        verifications_refused_by_budget=server.budget.refused,
        late_keyframes=server.state.late_keyframes,
        extra=server.two_stage.stats() if server.two_stage is not None else {})


def _link_dict(text: str) -> dict:
    from netmodels import parse_link

    spec = parse_link(text)
    d = spec.to_dict()
    d.setdefault("spec", str(spec))
    return d


def _descriptor_bits(name: str) -> int:
    from descriptors import default_registry

    return int(default_registry().info(name).bits)
