"""What a robot sends at each keyframe, by ``exchange.strategy``, and how it answers requests.

- :class:`FullExchange` (``full``): the whole keyframe (features + 3D) at once, as always.
- :class:`TwoStageExchange` (``two-stage``): a compact :class:`~mrsim.messages.GlobalMessage`
  (the ``global_words`` heaviest words of the keyframe's BoW vector, and its odometry pose);
  the full keyframe is kept in a bounded memory (the newest ``keyframe_memory`` keyframes) and
  sent only when the server's :class:`~mrsim.messages.RequestMessage` asks for it. Answers go
  through their own sender (``drop-oldest``, ``answer_backlog`` waiting) and their own queue
  of the uplink, served packet by packet in turn with the globals' (``mrsim.network``), so that
  neither stream pushes the other out or holds it behind a whole message.
- :class:`AdaptiveExchange` (``adaptive``): the full keyframe with as many features as the link
  is estimated to carry (:mod:`mrsim.robot.adaptive`); a keyframe it skips sends its pose alone
  (an :class:`~mrsim.messages.OdometryMessage`), handed to the link just before the next keyframe
  that goes (so the server receives the pose chain in order, never a pose after a newer one).
"""

from __future__ import annotations

from collections import OrderedDict, deque

import numpy as np

from mrsim.messages import GlobalMessage, KeyframeMessage, OdometryMessage
from mrsim.recorder import MessageRecord, Recorder
from mrsim.robot.sender import Outgoing


def top_words(bow, n_words: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``n_words`` heaviest words of a BoW vector (ties: lower id), sorted by id, weights
    L1-normalised again."""
    ids, w = np.asarray(bow.word_ids), np.asarray(bow.weights, np.float64)
    if len(ids) > n_words:
        keep = np.sort(np.lexsort((ids, -w))[:n_words])
        ids, w = ids[keep], w[keep]
    total = w.sum()
    return ids.astype(np.int32), (w / total if total > 0 else w)


class FullExchange:
    """Every keyframe whole, on the robot's one sender."""

    def __init__(self, env, state, sender, recorder: Recorder, compression: str = "none"):
        self.env = env
        self.state = state
        self.sender = sender
        self.rec = recorder
        self.compression = compression

    def _offer(self, sender, kind: str, msg_id: int, data: bytes, meta=None,
               n_features: int = 0) -> None:
        rec = MessageRecord(self.state.name, kind, msg_id, len(data), None, t_made_s=self.env.now,
                            n_features=n_features)
        self.rec.messages.append(rec)
        sender.offer(Outgoing(msg_id, data, rec, meta=meta))

    def on_keyframe(self, msg: KeyframeMessage, kf_rec) -> None:
        self._offer(self.sender, "keyframe", msg.keyframe_id, msg.encode(self.compression), kf_rec,
                    msg.n_features)

    primary_kind = "keyframe"  # the message each keyframe sends first

    def on_request(self, keyframe_ids) -> None:
        """Full keyframes are sent unasked; a request (there should be none) is ignored."""

    def stats(self) -> dict:
        """Strategy figures for summary.json (none for ``full``)."""
        return {}


class TwoStageExchange(FullExchange):
    primary_kind = "global"

    def __init__(self, env, state, sender, answer_sender, recorder: Recorder, vocabulary,
                 spec):
        super().__init__(env, state, sender, recorder, spec.compression)
        self.answer_sender = answer_sender
        self.vocab = vocabulary
        self.n_words = spec.global_words
        self.memory: OrderedDict[int, KeyframeMessage] = OrderedDict()
        self.memory_size = spec.keyframe_memory
        self.requested = 0  # keyframe ids asked for
        self.answered = 0
        self.unavailable = 0  # asked for, but no longer (or never) in memory

    def on_keyframe(self, msg: KeyframeMessage, kf_rec) -> None:
        ids, w = top_words(self.vocab.transform(msg.descriptors), self.n_words)
        g = GlobalMessage(msg.robot_id, msg.keyframe_id, msg.t_ns, msg.T_odom_body, ids, w)
        self._offer(self.sender, "global", msg.keyframe_id, g.encode(self.compression), kf_rec)
        self.memory[msg.keyframe_id] = msg
        while len(self.memory) > self.memory_size:
            self.memory.popitem(last=False)

    def stats(self) -> dict:
        return {"keyframes_requested": self.requested, "answers_sent": self.answered,
                "answers_unavailable": self.unavailable,
                "answers_dropped_by_sender": self.answer_sender.dropped_by_sender}

    def on_request(self, keyframe_ids) -> None:
        for k in keyframe_ids:
            self.requested += 1
            msg = self.memory.get(int(k))
            if msg is None:
                self.unavailable += 1
                continue
            self.answered += 1
            self._offer(self.answer_sender, "keyframe", msg.keyframe_id,
                        msg.encode(self.compression), n_features=msg.n_features)


class AdaptiveExchange(FullExchange):
    def __init__(self, env, state, sender, odometry_sender, recorder: Recorder, spec):
        from mrsim.robot.adaptive import AdaptiveController

        super().__init__(env, state, sender, recorder, spec.compression)
        self.odometry_sender = odometry_sender
        self.control = AdaptiveController(spec.latency_target_s, spec.min_feature_fraction)
        self.fractions: list[float] = []  # per keyframe sent
        self.skipped = 0
        self._handed: dict[int, float] = {}
        self._poses: deque = deque()  # (kf id, odometry bytes) of skipped keyframes, to send
        self._in_queue_bytes = 0

    def stats(self) -> dict:
        f = self.fractions
        return {"keyframes_skipped": self.skipped,
                "mean_feature_fraction": float(np.mean(f)) if f else None,
                "throughput_estimate_bps": self.control.rate_bps
                if self.control.rate_bps is None or np.isfinite(self.control.rate_bps) else None}

    # feedback, wired by the world to the keyframe sender's hooks
    def transmitted(self, item) -> None:
        """A keyframe goes to the link: the poses of the keyframes skipped before it go first,
        so that the server receives the pose chain in order."""
        while self._poses and self._poses[0][0] < item.msg_id:
            k, data = self._poses.popleft()
            self._offer(self.odometry_sender, "odometry", k, data)
        self._handed[id(item)] = self.env.now
        self._in_queue_bytes += len(item.data)

    def left_queue(self, item, t_s: float) -> None:
        self._in_queue_bytes -= len(item.data)
        self.control.on_left_queue(len(item.data), self._handed.pop(id(item), t_s), t_s)

    @property
    def waiting_bytes(self) -> int:
        """What the robot has not got out of its transmit queue yet: handed to the link and
        still queued there (any send policy), plus its own backlog."""
        return self._in_queue_bytes + sum(len(it.data) for it in self.sender.backlog)

    def delivered(self, item, t_s: float) -> None:
        self.control.on_delivered(t_s - item.record.t_made_s)

    def on_keyframe(self, msg: KeyframeMessage, kf_rec) -> None:
        full = msg.encode(self.compression)
        empty = _subset(msg, 0.0).encode(self.compression)
        plan = self.control.plan(self.env.now, len(full), len(empty), self.waiting_bytes)
        if not plan.send:
            self.skipped += 1
            odo = OdometryMessage(msg.robot_id, msg.keyframe_id, msg.t_ns, msg.T_odom_body)
            self._poses.append((msg.keyframe_id, odo.encode()))
            return
        sent = msg if plan.fraction >= 1.0 else _subset(msg, plan.fraction)
        data = full if sent is msg else sent.encode(self.compression)
        self.fractions.append(plan.fraction)
        self._offer(self.sender, "keyframe", msg.keyframe_id, data, kf_rec, sent.n_features)


def _subset(msg: KeyframeMessage, fraction: float) -> KeyframeMessage:
    """The strongest ``fraction`` of the window features and of the extra corners."""
    nw, n = msg.n_window, msg.n_features
    kw = int(round(nw * fraction))
    ke = int(round((n - nw) * fraction))
    idx = np.concatenate([np.arange(kw), nw + np.arange(ke)]).astype(np.int64)
    return KeyframeMessage(msg.robot_id, msg.keyframe_id, msg.t_ns, msg.T_odom_body,
                           msg.keypoints_xy[idx], msg.points3d_cam[:kw], msg.descriptors[idx],
                           msg.descriptor_code, msg.descriptor_bits)
