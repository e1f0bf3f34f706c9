"""Plain records appended by the SimPy processes; tabulated at the end (SimPy's monitoring advice)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


UPLINK_KINDS = ("keyframe", "global", "odometry")  # robot -> server
DOWNLINK_KINDS = ("request", "correction")  # server -> robot
MESSAGE_KINDS = UPLINK_KINDS + DOWNLINK_KINDS


@dataclass
class MessageRecord:
    robot: str
    kind: str  # one of MESSAGE_KINDS
    id: int
    size_bytes: int
    t_sent_s: float | None  # None: dropped by the send policy before reaching the link
    t_delivered_s: float | None = None
    outcome: str = "pending"  # delivered | lost | dropped-by-sender | in-flight
    t_made_s: float = 0.0  # when the message was created
    n_features: int = 0  # keyframe messages: the features they carry
    t_resolved_s: float | None = None  # when the link was done with it: delivered, or lost


@dataclass
class LoopRecord:
    t_s: float
    robot_a: str  # the candidate (older) keyframe's robot
    kf_a: int
    robot_b: str  # the query keyframe's robot
    kf_b: int
    kind: str  # intra | inter
    inliers: int
    accepted: bool
    reason: str
    true_loop: bool = False
    score: float = 0.0  # place-recognition (BoW L1) score of the candidate
    T_a_b: np.ndarray | None = field(default=None, repr=False)  # cam_b in cam_a, estimated


@dataclass
class LinkSample:
    robot: str
    direction: str  # up | down
    t_s: float
    queue_bytes: int
    offered_bytes: int
    delivered_bytes: int
    dropped_bytes: int


@dataclass
class KeyframeRecord:
    robot: str
    kf_id: int
    frame_index: int
    t_s: float  # simulation time of the keyframe
    sent: bool = False
    delivered: bool = False
    gt_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class Recorder:
    messages: list[MessageRecord] = field(default_factory=list)
    loops: list[LoopRecord] = field(default_factory=list)
    link_samples: list[LinkSample] = field(default_factory=list)
    keyframes: list[KeyframeRecord] = field(default_factory=list)
    decode_errors: int = 0  # messages the server could not decode (counted, dropped)
    robot_decode_errors: int = 0  # downlink messages a robot could not decode (counted, dropped)
    log: list[str] = field(default_factory=list)
