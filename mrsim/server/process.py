"""The central server: a SimPy process that receives keyframes, closes loops, optimises the
multi-robot pose graph and sends corrections back.

Processing time is modelled (``server.process_keyframe_s`` per keyframe, ``process_optimise_s``
per optimisation), not measured, so runs are deterministic. By default the server optimises after
every keyframe that added an accepted loop; with ``server.optimise_period_s`` > 0 it optimises at
most once per period (a due-time item through its inbox), taking every loop accepted since.
``server.workers`` copies of :meth:`Server.process` take messages from the one inbox (a server
with that many cores): each message costs one worker its modelled time, then its algorithms run
at once on the shared state, so messages are still handled one at a time, in the order their
modelled time ends; one worker (the default) is the single-threaded server. The algorithms live
in pure modules (``bow``, ``verify``, ``posegraph``, ``pcm``); this module only sequences them.
The two-stage exchange's requests and answers are ``mrsim.server.two_stage``; the loop-closure
budget ``mrsim.server.budget``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mrsim.config.scenario import ServerSpec
from mrsim.messages import (
    CodecError,
    CorrectionMessage,
    GlobalMessage,
    KeyframeMessage,
    OdometryMessage,
    decode,
)
from mrsim.recorder import LoopRecord, Recorder
from mrsim.server.budget import VerifyBudget


OPTIMISE_DUE = object()  # inbox item: a periodic optimisation (server.optimise_period_s) is due


@dataclass
class ServerKeyframe:
    robot: int
    kf_id: int
    t_s: float  # when the server processed it
    T_odom_body: np.ndarray
    msg: object  # KeyframeMessage, GlobalMessage (two-stage) or OdometryMessage (pose only)
    bow: object  # None for a pose-only keyframe
    full: KeyframeMessage | None = None  # features + 3D, once the server has them


@dataclass
class ServerState:
    keyframes: dict[tuple[int, int], ServerKeyframe] = field(default_factory=dict)
    first_kf: dict[int, int] = field(default_factory=dict)
    last_kf: dict[int, int] = field(default_factory=dict)
    corrections_sent: int = 0
    late_keyframes: int = 0  # arrived after a newer keyframe of their robot: dropped
    optimisations: int = 0


class Server:
    """Holds the server's algorithms and state; ``process`` is the SimPy process."""

    def __init__(self, env, spec: ServerSpec, robot_names: list[str], T_B_C: list[np.ndarray],
                 K: list[np.ndarray], binary: bool, descriptor_code: int, vocabulary,
                 recorder: Recorder, rng: np.random.Generator,
                 send_correction: Callable[[int, bytes, int], None],
                 loop_truth: Callable[[int, int, int, int, np.ndarray], bool],
                 exchange=None, send_request: Callable[[int, bytes, int], None] | None = None):
        from mrsim.server.bow import BowDatabase
        from mrsim.server.posegraph import MultiRobotPoseGraph

        self.env = env
        self.spec = spec
        self.names = robot_names
        self.T_B_C = T_B_C
        self.K = K
        self.binary = binary
        self.code = descriptor_code
        self.vocab = vocabulary
        self.db = BowDatabase(shortlist_postings=spec.bow_shortlist_postings or None)
        self.graph = MultiRobotPoseGraph(
            robust_kernel=spec.robust_kernel, optimizer=spec.optimizer,
            outlier_rejection=spec.outlier_rejection, isam2_extra_updates=1,
        )
        self.rec = recorder
        self.rng = rng
        self.send_correction = send_correction
        self.loop_truth = loop_truth
        self.state = ServerState()
        self.inbox = None  # simpy.Store, set by process()
        self._seq = 0
        self._graph_loops: list = []
        self._last_loop_t: dict[tuple[int, int], float] = {}  # (robot, other) -> data time
        self._last_bow_kf: dict[int, int] = {}  # robot -> its newest keyframe with a BoW vector
        self.budget = VerifyBudget(spec.verify_budget, spec.verify_budget_period_s)
        self._optimise_due = False  # an OPTIMISE_DUE item is on its way, or being done
        self._loops_waiting = False  # loops accepted since the last optimisation began
        self._last_optimise_s = -np.inf
        self.two_stage = None
        if exchange is not None and exchange.strategy == "two-stage":
            from mrsim.server.two_stage import TwoStage

            self.two_stage = TwoStage(self, exchange, send_request)

    # -- SimPy -------------------------------------------------------------------------------
    def process(self, inbox):
        self.inbox = inbox
        while True:
            data = yield inbox.get()
            if data is OPTIMISE_DUE:
                self._loops_waiting = False
                if self.spec.process_optimise_s > 0:
                    yield self.env.timeout(self.spec.process_optimise_s)
                self.optimise_and_correct()
                self._last_optimise_s = self.env.now
                self._optimise_due = False
                if self._loops_waiting:  # another worker accepted loops meanwhile
                    self._schedule_optimisation()
                continue
            if self.two_stage is not None and self.two_stage.is_timer(data):
                added = self.two_stage.expire(data)
            else:
                if self.spec.process_keyframe_s > 0:  # per message received
                    yield self.env.timeout(self.spec.process_keyframe_s)
                try:
                    msg = decode(data, {self.code: self.binary})
                except CodecError as exc:
                    self.rec.decode_errors += 1
                    self.rec.log.append(f"{self.env.now:.3f}s: rejected message: {exc}")
                    continue
                added = self.handle(msg)
            if added and self.spec.optimise_period_s > 0:
                self._loops_waiting = True
                self._schedule_optimisation()
            elif added:
                if self.spec.process_optimise_s > 0:
                    yield self.env.timeout(self.spec.process_optimise_s)
                self.optimise_and_correct()

    def _schedule_optimisation(self) -> None:
        """An optimisation one period after the last (now, if that is past); one at a time
        (loops accepted while one is being done get the next)."""
        if self._optimise_due:
            return
        self._optimise_due = True
        delay = max(self._last_optimise_s + self.spec.optimise_period_s - self.env.now, 0.0)

        def due():
            if delay > 0:
                yield self.env.timeout(delay)
            self.inbox.put(OPTIMISE_DUE)

        self.env.process(due())

    # -- algorithms ----------------------------------------------------------------------------
    def handle(self, msg) -> bool:
        """One decoded message; True when the graph gained an accepted loop. A keyframe older
        than the robot's newest in the graph (or one it has) is counted and dropped: the pose
        chain only grows forward."""
        if isinstance(msg, KeyframeMessage) and self.two_stage is not None:
            return self.two_stage.on_answer(msg)
        if isinstance(msg, (KeyframeMessage, GlobalMessage, OdometryMessage)):
            r, k = msg.robot_id, msg.keyframe_id
            if k <= self.state.last_kf.get(r, -1):
                self.state.late_keyframes += 1
                return False
        if isinstance(msg, KeyframeMessage):
            return self.handle_keyframe(msg)
        if isinstance(msg, GlobalMessage) and self.two_stage is not None:
            return self.two_stage.on_global(msg)
        if isinstance(msg, OdometryMessage):
            self.add_pose(msg)
        return False  # a correction or request sent to the server, or an unexpected kind

    def handle_keyframe(self, msg: KeyframeMessage) -> bool:
        """Add a keyframe, look for loops; True when the graph gained an accepted loop."""
        kf, candidates, norm = self.admit(msg, self.vocab.transform(msg.descriptors), msg)
        return self.verify_candidates(kf, candidates, norm)

    def add_pose(self, msg) -> None:
        """A keyframe known by its odometry pose alone: it joins the pose chain, not the
        place-recognition database."""
        r, k = msg.robot_id, msg.keyframe_id
        self.graph.add_keyframe(r, k, msg.T_odom_body)
        self.state.first_kf.setdefault(r, k)
        self.state.last_kf[r] = k
        self.state.keyframes[(r, k)] = ServerKeyframe(r, k, self.env.now, msg.T_odom_body, msg,
                                                      None)

    def admit(self, msg, bow, full: KeyframeMessage | None):
        """Add a keyframe (full, or a two-stage global) to the graph and the database; its
        place-recognition candidates and the score normalisation."""
        r, k = msg.robot_id, msg.keyframe_id
        kf = ServerKeyframe(r, k, self.env.now, msg.T_odom_body, msg, bow, full)
        self.graph.add_keyframe(r, k, msg.T_odom_body)
        self.state.first_kf.setdefault(r, k)
        t_data = msg.t_ns * 1e-9
        gap_s = self.spec.intra_min_gap_s

        def exclude(key) -> bool:
            other = self.state.keyframes[key]
            return other.robot == r and abs(other.msg.t_ns * 1e-9 - t_data) < gap_s

        # DBoW2's normalisation: scores relative to the score against the robot's previous keyframe
        prev = self.state.keyframes.get((r, self._last_bow_kf.get(r, -1)))
        self.state.last_kf[r] = k
        self._last_bow_kf[r] = k
        from mrsim.server.bow import l1_score

        norm = l1_score(bow, prev.bow) if prev is not None else 1.0
        min_score = max(self.spec.min_score, self.spec.min_score_ratio * norm)
        cooling = {o for (q, o), t in self._last_loop_t.items()
                   if q == r and t_data - t < self.spec.loop_cooldown_s}
        others = set(self.state.last_kf) | {r}
        candidates = []
        if not others <= cooling:  # some robot pair may still close a loop now
            candidates = self.db.query(
                bow, self.spec.top_k, min_score=min_score,
                exclude=lambda key: exclude(key) or self.state.keyframes[key].robot in cooling)
        self.db.add((r, k), bow)
        self.state.keyframes[(r, k)] = kf
        return kf, candidates, norm

    def verify_candidates(self, kf: ServerKeyframe, candidates, norm: float,
                          charge: bool = True) -> bool:
        """Verify candidates best first (at most one verified loop per kind); True when the
        graph gained an accepted loop. Candidates whose features the server lacks are left out;
        ``charge``: each verification counts against the budget (two-stage charges requests)."""
        r, k = kf.robot, kf.kf_id
        t_data = kf.msg.t_ns * 1e-9
        added = False
        kinds_done: set[str] = set()
        spec = self._speculate(kf, [self.state.keyframes[key] for key, _ in candidates])
        for i, (key, score) in enumerate(candidates):
            cand = self.state.keyframes[key]
            kind = "intra" if cand.robot == r else "inter"
            if kind in kinds_done or cand.full is None:
                continue
            if charge and not self.budget.take(r, cand.robot, self.env.now):
                continue
            res = spec.result(i, self.rng)
            accepted = bool(res.accepted)
            reason = "" if accepted else str(res.reason)
            T_cc = res.T_cand_query if accepted else None
            loop_id = None
            if accepted:
                T_Ba_Bb = self.T_B_C[cand.robot] @ T_cc @ np.linalg.inv(self.T_B_C[r])
                decision = self.graph.add_loop(cand.robot, cand.kf_id, r, k, T_Ba_Bb,
                                               inliers=int(res.inliers))
                loop_id = decision.loop_id
                kinds_done.add(kind)  # verified: no second candidate of this kind
                added = added or decision.accepted
                if decision.accepted:
                    self._last_loop_t[(r, cand.robot)] = t_data
                    latest = self.state.keyframes[(cand.robot, self.state.last_kf[cand.robot])]
                    self._last_loop_t[(cand.robot, r)] = latest.msg.t_ns * 1e-9  # its own clock
                accepted, reason = decision.accepted, decision.reason
            truth = bool(self.loop_truth(cand.robot, cand.kf_id, r, k, T_cc)) if T_cc is not None else False
            lr = LoopRecord(self.env.now, self.names[cand.robot], cand.kf_id, self.names[r], k,
                            kind, int(res.inliers), accepted, reason, truth, float(score / norm) if norm > 0 else 0.0, T_cc)
            self.rec.loops.append(lr)
            if loop_id is not None:
                self._graph_loops.append((loop_id, lr))
        return added

    def refresh_loop_status(self) -> None:
        """PCM may accept a pending loop, or reject an accepted one, as more loops arrive."""
        for loop_id, lr in self._graph_loops:
            status = self.graph.loop_status(loop_id)
            lr.accepted = status == "active"
            lr.reason = "" if lr.accepted else f"pose graph: {status}"

    def _speculate(self, query: ServerKeyframe, cands: list[ServerKeyframe]):
        """The verifications of ``query`` against ``cands``, run ahead in threads where the
        candidate has features (:mod:`mrsim.server.speculate`: same results as in sequence)."""
        from mrsim.server.speculate import Speculation, default_workers, shared_pool
        from mrsim.server.verify import KeyframeObs, match_candidate, solve_pnp

        items = [c if c.full is not None else None for c in cands]
        q = query.full if any(c is not None for c in items) else None
        q_obs = None if q is None else KeyframeObs(q.keypoints_xy, q.descriptors, q.points3d_cam)
        K, spec = self.K[query.robot], self.spec

        def match(cand: ServerKeyframe):
            c = cand.full
            return match_candidate(q_obs, KeyframeObs(c.keypoints_xy, c.descriptors, c.points3d_cam),
                                   binary=self.binary, ratio=spec.ratio)

        def solve(cand: ServerKeyframe, matches, order):
            return solve_pnp(matches, order, K, min_inliers=spec.min_inliers,
                             reproj_px=spec.reproj_px, method=spec.pnp_method)

        return Speculation(items, match, solve, self.rng, spec.min_inliers,
                           shared_pool(default_workers(spec.pnp_method)))

    def optimise_and_correct(self) -> None:
        self.graph.update()
        self.state.optimisations += 1
        for r in sorted(self.state.last_kf):
            self._seq += 1
            C = self.correction(r)
            msg = CorrectionMessage(r, self._seq, self.state.last_kf[r], self.graph.group_of(r), C)
            self.send_correction(r, msg.encode(), self._seq)
            self.state.corrections_sent += 1

    def correction(self, r: int) -> np.ndarray:
        """Drift correction of robot ``r`` in its own frame (anchored at its first keyframe):
        online pose = correction @ T_odom_body. Identity while no loop touched the robot."""
        last, first = self.state.last_kf[r], self.state.first_kf[r]
        T_map_last = self.graph.pose(r, last)
        T_map_first = self.graph.pose(r, first)
        T_map_odom = T_map_last @ np.linalg.inv(self.state.keyframes[(r, last)].T_odom_body)
        T_map_r0 = T_map_first @ np.linalg.inv(self.state.keyframes[(r, first)].T_odom_body)
        return np.linalg.inv(T_map_r0) @ T_map_odom

    def final_poses(self) -> dict[int, dict[int, np.ndarray]]:
        """Final estimate after a last optimisation: robot -> kf id -> T_map_body."""
        if self.state.keyframes:
            self.graph.update(final=True)
        self.refresh_loop_status()
        out: dict[int, dict[int, np.ndarray]] = {}
        for (r, k) in self.state.keyframes:
            out.setdefault(r, {})[k] = self.graph.pose(r, k)
        return out

