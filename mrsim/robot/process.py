"""The robot: a SimPy process replaying one sequence at its own timestamps.

At every frame it steps its odometry and records its online pose (odometry corrected by the
latest correction received on the downlink); at keyframes it packs a KeyframeMessage and hands it
to its exchange strategy (``mrsim.robot.exchange``), which decides what goes on the uplink.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrsim.messages import CodecError, CorrectionMessage, KeyframeMessage, RequestMessage, decode
from mrsim.recorder import KeyframeRecord, Recorder
from mrsim.robot.features import FeatureStore, noisy_points3d


@dataclass
class RobotState:
    """Everything one robot knows and has done; filled as the simulation runs."""

    name: str
    robot_id: int
    sequence_name: str
    start_offset_s: float
    frame_index: np.ndarray  # (F,) indices into the sequence's frames that are replayed
    t_data_s: np.ndarray  # (F,) dataset time of those frames, seconds
    T_world_body_gt: np.ndarray  # (F, 4, 4)
    T_odom_body: np.ndarray  # (F, 4, 4) causal odometry (precomputed; it only uses the past)
    keyframes: np.ndarray  # positions into the F frames that are keyframes
    T_B_C: np.ndarray  # cam0 -> body
    K: np.ndarray  # feature camera intrinsics
    T_fix_odom: np.ndarray = field(default_factory=lambda: np.eye(4))  # latest correction
    correction_seq: int = -1
    corrections_applied: int = 0
    T_online_body: np.ndarray | None = None  # (F, 4, 4), filled frame by frame
    kf_frame_pos: dict[int, int] = field(default_factory=dict)  # kf id -> frame position
    map_id: int = -1

    def t_sim_s(self, pos) -> np.ndarray:
        return self.start_offset_s + (self.t_data_s[pos] - self.t_data_s[0])


def robot_process(env, state: RobotState, exchange, features: FeatureStore, feature_spec,
                  descriptor_code: int, descriptor_bits: int, rng: np.random.Generator,
                  recorder: Recorder):
    """``exchange`` (:mod:`mrsim.robot.exchange`) decides what each keyframe sends."""
    state.T_online_body = np.empty_like(state.T_odom_body)
    kf_positions = set(int(k) for k in state.keyframes)
    kf_id = 0
    t_sim = state.t_sim_s(np.arange(len(state.frame_index)))
    for pos in range(len(state.frame_index)):
        if t_sim[pos] > env.now:
            yield env.timeout(t_sim[pos] - env.now)
        state.T_online_body[pos] = state.T_fix_odom @ state.T_odom_body[pos]
        if pos not in kf_positions:
            continue
        f = features.get(int(state.frame_index[pos]))
        pts = noisy_points3d(f, state.K, feature_spec, rng)
        msg = KeyframeMessage(
            state.robot_id, kf_id, int(round(state.t_data_s[pos] * 1e9)), state.T_odom_body[pos],
            f.keypoints_xy, pts, f.descriptors, descriptor_code, descriptor_bits,
        )
        gt = state.T_world_body_gt[pos][:3, 3]
        kf_rec = KeyframeRecord(state.name, kf_id, int(state.frame_index[pos]), float(env.now),
                                gt_xyz=(float(gt[0]), float(gt[1]), float(gt[2])))
        recorder.keyframes.append(kf_rec)
        state.kf_frame_pos[kf_id] = pos
        exchange.on_keyframe(msg, kf_rec)
        kf_id += 1


def apply_correction(state: RobotState, msg: CorrectionMessage) -> None:
    """Downlink delivery: keep the newest correction (messages may arrive out of order)."""
    if msg.sequence <= state.correction_seq:
        return
    state.correction_seq = msg.sequence
    state.T_fix_odom = msg.T_map_odom
    state.map_id = msg.map_id
    state.corrections_applied += 1


def handle_downlink(state: RobotState, exchange, data: bytes, recorder: Recorder,
                    t_s: float) -> None:
    """A downlink message reached the robot: a correction is applied, a request answered; bytes
    that do not decode (or a message for another robot) are counted and dropped."""
    try:
        msg = decode(data)
    except CodecError as exc:
        recorder.robot_decode_errors += 1
        recorder.log.append(f"{t_s:.3f}s: {state.name} rejected a downlink message: {exc}")
        return
    if getattr(msg, "robot_id", state.robot_id) != state.robot_id:
        recorder.robot_decode_errors += 1
        recorder.log.append(f"{t_s:.3f}s: {state.name} rejected a message for robot "
                            f"{msg.robot_id}")
        return
    if isinstance(msg, CorrectionMessage):
        apply_correction(state, msg)
    elif isinstance(msg, RequestMessage):
        exchange.on_request(msg.keyframe_ids)
