"""The server's multi-robot pose graph on gtsam.

Nodes are keyframes ``(robot, kf_id)``; each robot's consecutive keyframes are joined by
odometry between-factors whose noise grows with the motion between them; loop closures (intra-
and inter-robot) are between-factors under a robust kernel (Huber or Cauchy). Each robot's
odometry frame is unknown to the others: a robot starts in a group (a map) of its own, anchored
by a prior on its first keyframe at its odometry pose. The first accepted loop between two
groups merges them: the group of the robot seen first keeps its frame, the other group's
trajectories are moved into it through that loop, and its prior is dropped (one prior per
group).

Outlier rejection of loops: ``pcm`` (pairwise consistency maximisation, :mod:`mrsim.server.pcm`,
on inter-robot loops: a loop counts once it belongs to the largest mutually consistent set
between its two robots, holding at least ``pcm.min_clique_size`` loops, and stops counting if a
larger set that excludes it appears), ``gnc`` (gtsam's graduated non-convexity over LM, run in
batch whatever the optimizer, odometry and priors as known inliers; loops it weighs out are
reported as outliers), or ``none`` (the robust kernel alone).

Optimizers: ``isam2`` (incremental: each keyframe is one cheap update) or ``lm`` (batch
Levenberg-Marquardt, run only when loops changed; new keyframes are chained on by odometry in
between). Poses are ``T_map_body`` 4x4 arrays, ``map`` being the frame of the robot's group.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from mrsim.errors import ConfigError, allowed_list, did_you_mean
from mrsim.geometry import inv_T, relative_T, rotation_angle
from mrsim.server.pcm import IncrementalPcm, PcmConfig, PcmLoop

NodeKey = tuple[Hashable, int]  # (robot, kf_id)

OPTIMIZERS = ("isam2", "lm")
OUTLIER_REJECTION = ("pcm", "gnc", "none")
ROBUST_KERNELS = ("cauchy", "huber", "none")
GNC_LOSSES = ("tls", "gm")


def _choice(field_name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(
            f"{field_name} '{value}' is not allowed{did_you_mean(value, allowed)}; "
            f"allowed: {allowed_list(allowed)}"
        )


@dataclass(frozen=True)
class PoseGraphConfig:
    """Optimizer, outlier rejection, kernels and noise of the pose graph.

    Odometry sigmas grow with the motion between consecutive keyframes: translation
    ``odom_trans_per_m * |dt|``, rotation ``odom_rot_per_rad * |dR| + odom_rot_per_m * |dt|``,
    each at least its ``*_min``. ``robust_kernel_width`` is in units of the loop's sigmas. A
    loop's sigmas are scaled by ``sqrt(loop_ref_inliers / inliers)`` (within 0.5..2) when its
    inlier count is given.
    """

    optimizer: str = "isam2"
    outlier_rejection: str = "pcm"
    robust_kernel: str = "cauchy"
    robust_kernel_width: float = 1.0
    odom_trans_per_m: float = 0.02
    odom_rot_per_rad: float = 0.02
    odom_rot_per_m: float = 0.002
    odom_trans_min_m: float = 0.002
    odom_rot_min_rad: float = 0.001
    loop_sigma_trans_m: float = 0.05
    loop_sigma_rot_rad: float = 0.02
    loop_ref_inliers: int = 50
    prior_sigma: float = 1e-4
    pcm: PcmConfig = field(default_factory=PcmConfig)
    isam2_relinearize_threshold: float = 0.01
    isam2_extra_updates: int = 1
    lm_max_iterations: int = 100
    gnc_loss: str = "tls"
    gnc_inlier_weight: float = 0.5  # loops weighed below this by GNC count as outliers

    def __post_init__(self) -> None:
        _choice("pose_graph.optimizer", self.optimizer, OPTIMIZERS)
        _choice("pose_graph.outlier_rejection", self.outlier_rejection, OUTLIER_REJECTION)
        _choice("pose_graph.robust_kernel", self.robust_kernel, ROBUST_KERNELS)
        _choice("pose_graph.gnc_loss", self.gnc_loss, GNC_LOSSES)
        for name in (
            "robust_kernel_width", "odom_trans_min_m", "odom_rot_min_rad", "loop_sigma_trans_m",
            "loop_sigma_rot_rad", "loop_ref_inliers", "prior_sigma",
        ):
            if not getattr(self, name) > 0:
                raise ConfigError(f"pose_graph.{name} must be > 0, got {getattr(self, name)}")
        for name in ("odom_trans_per_m", "odom_rot_per_rad", "odom_rot_per_m"):
            if getattr(self, name) < 0:
                raise ConfigError(f"pose_graph.{name} must be >= 0, got {getattr(self, name)}")

    @property
    def batch(self) -> bool:
        """Whether optimisation runs in batch (LM or GNC) rather than through ISAM2."""
        return self.optimizer == "lm" or self.outlier_rejection == "gnc"


# status of a loop closure in the graph
ACTIVE = "active"  # a factor in the graph
PENDING = "pending"  # inter-robot, waiting for a large enough consistent set (PCM)
REJECTED = "rejected"  # inter-robot, outside the maximum consistent set (PCM)
OUTLIER = "outlier"  # in the graph, but weighed out by GNC


class LoopDecision(NamedTuple):
    """What :meth:`MultiRobotPoseGraph.add_loop` decided at once (PCM may change it later)."""

    accepted: bool
    reason: str  # '' when accepted
    loop_id: int


@dataclass
class GraphLoop:
    loop_id: int
    a: NodeKey
    b: NodeKey
    T_a_b: np.ndarray  # body of a <- body of b
    sigma_trans_m: float
    sigma_rot_rad: float
    status: str = ACTIVE

    @property
    def inter_robot(self) -> bool:
        return self.a[0] != self.b[0]


class _Estimates:
    """``T_map_body`` by key: the latest solution, or the initial guess of keys not yet solved.

    After an ISAM2 update nothing is copied out: an entry is fetched from ISAM2 when it is
    first read (a server reads a few per update: each robot's first and latest keyframe), and
    :meth:`all` fetches every stale entry at once.
    """

    def __init__(self) -> None:
        self._T: list[np.ndarray] = []
        self._stale: list[bool] = []
        self._n_stale = 0
        self._n_solved = 0  # keys 0 .. n_solved-1 are in ``_isam``'s solution
        self._isam = None  # whose solution the stale entries are

    def __len__(self) -> int:
        return len(self._T)

    def __getitem__(self, key: int) -> np.ndarray:
        if self._stale[key]:
            self._T[key] = self._isam.calculateEstimatePose3(key).matrix()
            self._stale[key] = False
            self._n_stale -= 1
        return self._T[key]

    def append(self, T: np.ndarray) -> None:
        self._T.append(T)
        self._stale.append(False)

    def from_isam(self, isam) -> None:
        """Every key solved so far now reads from ``isam``'s current solution."""
        self._isam = isam
        self._stale = [True] * len(self._T)
        self._n_stale = self._n_solved = len(self._T)

    def set_all(self, T: list[np.ndarray]) -> None:
        self._T = list(T)
        self._stale = [False] * len(self._T)
        self._n_stale = 0

    def all(self) -> list[np.ndarray]:
        if self._n_stale > len(self._T) // 8:  # one bulk read beats many single ones
            import gtsam

            rows = gtsam.utilities.extractPose3(self._isam.calculateEstimate())
            T = _rows_to_T(rows[:self._n_solved])
            for k in range(self._n_solved):
                if self._stale[k]:
                    self._T[k] = T[k]
            self._stale = [False] * len(self._T)
            self._n_stale = 0
        return [self[k] for k in range(len(self._T))]


def _rows_to_T(rows: np.ndarray) -> np.ndarray:
    """gtsam ``extractPose3`` rows (N, 12: R row-major, then t) -> (N, 4, 4)."""
    T = np.zeros((len(rows), 4, 4))
    T[:, :3, :3] = rows[:, :9].reshape(-1, 3, 3)
    T[:, :3, 3] = rows[:, 9:]
    T[:, 3, 3] = 1.0
    return T


@dataclass
class _Robot:
    name: Hashable
    order: int
    kf_ids: list[int] = field(default_factory=list)
    T_odom_body: dict[int, np.ndarray] = field(default_factory=dict)
    path_m: dict[int, float] = field(default_factory=dict)


class MultiRobotPoseGraph:
    """Keyframes and loops in, optimised ``T_map_body`` and per-robot corrections out.

    Call :meth:`add_keyframe` for every keyframe (in each robot's order), :meth:`add_loop` for
    every verified loop, then :meth:`optimize`. Build with a :class:`PoseGraphConfig` or with
    its fields as keywords: ``MultiRobotPoseGraph(optimizer="lm", outlier_rejection="gnc")``.
    Deterministic.
    """

    def __init__(self, config: PoseGraphConfig | None = None, **overrides):
        if config is not None and overrides:
            raise TypeError("give either a PoseGraphConfig or its fields as keywords, not both")
        self.config = config or PoseGraphConfig(**overrides)
        self._robots: dict[Hashable, _Robot] = {}
        self._key: dict[NodeKey, int] = {}
        self._node: list[NodeKey] = []
        self._odom: list[tuple[int, int, np.ndarray, np.ndarray]] = []  # key_a, key_b, T, sigmas
        self._loops: list[GraphLoop] = []
        self._pcm: dict[tuple[Hashable, Hashable], tuple[IncrementalPcm, list[int]]] = {}
        self._estimate = _Estimates()  # by key: T_map_body, latest solution or guess
        self._group_root: dict[Hashable, Hashable] = {}  # robot -> first robot of its group
        self._isam = None
        self._new_factors: list = []  # gtsam factors not yet given to ISAM2
        self._new_keys: list[int] = []  # keys not yet given to ISAM2
        self._regroup = False  # groups or the set of active loops changed non-additively
        self._loops_changed = False  # loops to optimise over since the last optimize()

    # ---------------------------------------------------------------- input

    def add_keyframe(self, robot: Hashable, kf_id: int, T_odom_body: np.ndarray) -> None:
        """A robot's keyframe with its odometry pose (in the robot's own odometry frame)."""
        T_odom_body = np.asarray(T_odom_body, dtype=np.float64)
        if (robot, kf_id) in self._key:
            raise ValueError(f"keyframe {(robot, kf_id)!r} is already in the pose graph")
        rob = self._robots.get(robot)
        if rob is None:
            rob = self._robots[robot] = _Robot(robot, len(self._robots))
            self._group_root[robot] = robot
        if rob.kf_ids and kf_id < rob.kf_ids[-1]:
            raise ValueError(f"keyframe {kf_id} of {robot!r} arrives after {rob.kf_ids[-1]}")
        key = len(self._node)
        self._key[(robot, kf_id)] = key
        self._node.append((robot, kf_id))
        if rob.kf_ids:
            prev_kf = rob.kf_ids[-1]
            prev = self._key[(robot, prev_kf)]
            delta = relative_T(rob.T_odom_body[prev_kf], T_odom_body)
            sigmas = self._odom_sigmas(delta)
            self._odom.append((prev, key, delta, sigmas))
            self._estimate.append(self._estimate[prev] @ delta)
            self._new_factors.append(self._between(prev, key, delta, sigmas, robust=False))
            rob.path_m[kf_id] = rob.path_m[prev_kf] + float(np.linalg.norm(delta[:3, 3]))
        else:
            self._estimate.append(T_odom_body.copy())
            self._new_factors.append(self._prior(key, T_odom_body))
            rob.path_m[kf_id] = 0.0
        rob.kf_ids.append(kf_id)
        rob.T_odom_body[kf_id] = T_odom_body
        self._new_keys.append(key)

    def add_loop(
        self,
        robot_a: Hashable,
        kf_a: int,
        robot_b: Hashable,
        kf_b: int,
        T_a_b: np.ndarray,
        *,
        inliers: int | None = None,
        sigma_trans_m: float | None = None,
        sigma_rot_rad: float | None = None,
    ) -> LoopDecision:
        """A verified loop: ``T_a_b`` is keyframe b's body pose in keyframe a's body frame.

        Sigmas default to the config's, scaled by the inlier count when given. Returns whether
        the loop counts now; :meth:`loop_status` tells later (PCM can accept a pending loop or
        reject an accepted one as more loops arrive).
        """
        a, b = (robot_a, kf_a), (robot_b, kf_b)
        for node in (a, b):
            if node not in self._key:
                raise ValueError(f"loop end {node!r} is not a keyframe of the pose graph")
        if a == b:
            raise ValueError(f"a loop needs two different keyframes, got {a!r} twice")
        c = self.config
        scale = 1.0 if not inliers else float(np.clip(np.sqrt(c.loop_ref_inliers / inliers), 0.5, 2.0))
        rec = GraphLoop(
            loop_id=len(self._loops),
            a=a,
            b=b,
            T_a_b=np.asarray(T_a_b, dtype=np.float64),
            sigma_trans_m=(c.loop_sigma_trans_m * scale if sigma_trans_m is None else sigma_trans_m),
            sigma_rot_rad=(c.loop_sigma_rot_rad * scale if sigma_rot_rad is None else sigma_rot_rad),
        )
        self._loops.append(rec)
        if rec.inter_robot and c.outlier_rejection == "pcm":
            self._add_through_pcm(rec)
        else:
            self._activate(rec)
        accepted = rec.status == ACTIVE
        reason = "" if accepted else f"pcm: {rec.status}"
        return LoopDecision(accepted, reason, rec.loop_id)

    # ---------------------------------------------------------------- output

    def optimize(self, final: bool = False) -> dict[NodeKey, np.ndarray]:
        """Bring the estimate up to date (:meth:`update`); returns ``T_map_body`` of every
        keyframe."""
        self.update(final)
        return dict(zip(self._node, self._estimate.all()))

    def update(self, final: bool = False) -> None:
        """Bring the estimate up to date; read it with :meth:`pose` and :meth:`correction`.

        ``final`` runs one batch optimisation over the whole graph (LM, or GNC) whatever the
        optimizer, for the best final estimate.
        """
        if self._regroup:
            self._rebuild_frames()
        if final:
            self._batch_optimize()
            self._isam = None  # ISAM2, if used again, restarts from the batch solution
        elif not self.config.batch:
            self._update_isam2()
        elif self._loops_changed:
            self._batch_optimize()
        self._new_factors, self._new_keys = [], []
        self._regroup = self._loops_changed = False

    def pose(self, robot: Hashable, kf_id: int) -> np.ndarray:
        """``T_map_body`` of one keyframe from the latest :meth:`optimize` (or initial guess)."""
        return self._estimate[self._key[(robot, kf_id)]].copy()

    def correction(self, robot: Hashable) -> np.ndarray:
        """``T_map_odom``: how the robot's odometry frame sits in its group's map frame now.

        From its latest keyframe: ``T_map_body(latest) @ inv(T_odom_body(latest))``.
        """
        rob = self._robots[robot]
        last = rob.kf_ids[-1]
        return self._estimate[self._key[(robot, last)]] @ inv_T(rob.T_odom_body[last])

    def group_of(self, robot: Hashable) -> Hashable:
        """The robot whose frame is the map of ``robot``'s group (the group's first robot)."""
        return self._group_root[robot]

    def groups(self) -> dict[Hashable, list[Hashable]]:
        """Group root -> its robots, in the order robots appeared."""
        out: dict[Hashable, list[Hashable]] = {}
        for name in self._robots:
            out.setdefault(self._group_root[name], []).append(name)
        return out

    def loop_status(self, loop_id: int) -> str:
        """'active', 'pending' or 'rejected' (PCM), or 'outlier' (GNC)."""
        return self._loops[loop_id].status

    @property
    def loops(self) -> list[GraphLoop]:
        return list(self._loops)

    @property
    def n_keyframes(self) -> int:
        return len(self._node)

    # ---------------------------------------------------------------- loops and groups

    def _activate(self, rec: GraphLoop) -> None:
        rec.status = ACTIVE
        self._loops_changed = True
        if self._group_root[rec.a[0]] != self._group_root[rec.b[0]]:
            self._regroup = True  # a merge: the other group moves into this frame
        elif not self._regroup:
            self._new_factors.append(self._loop_factor(rec))

    def _add_through_pcm(self, rec: GraphLoop) -> None:
        flip = self._robots[rec.a[0]].order > self._robots[rec.b[0]].order
        first, second = (rec.b, rec.a) if flip else (rec.a, rec.b)
        pcm, members = self._pcm.setdefault(
            (first[0], second[0]), (IncrementalPcm(self.config.pcm), [])
        )
        rob_1, rob_2 = self._robots[first[0]], self._robots[second[0]]
        before = {members[i] for i in pcm.accepted}
        members.append(rec.loop_id)
        accepted = pcm.add(
            PcmLoop(
                T_a_b=inv_T(rec.T_a_b) if flip else rec.T_a_b,
                T_oa_a=rob_1.T_odom_body[first[1]],
                T_ob_b=rob_2.T_odom_body[second[1]],
                path_a_m=rob_1.path_m[first[1]],
                path_b_m=rob_2.path_m[second[1]],
                sigma_trans_m=rec.sigma_trans_m,
                sigma_rot_rad=rec.sigma_rot_rad,
            )
        )
        after = {members[i] for i in accepted}
        for loop_id in members:
            if loop_id not in after:
                self._loops[loop_id].status = REJECTED if after else PENDING  # no clique yet
        if before - after:  # loops leave the graph: rebuild it without them
            self._regroup = True
            self._loops_changed = True
        for loop_id in sorted(after - before):
            self._activate(self._loops[loop_id])

    def _active_loops(self) -> list[GraphLoop]:
        return [r for r in self._loops if r.status in (ACTIVE, OUTLIER)]

    def _rebuild_frames(self) -> None:
        """Recompute groups from the active inter-robot loops and move robots into their map.

        Each robot keeps the shape of its current estimate (poses relative to its first
        keyframe). A group's first robot sits with its first keyframe at its odometry pose; any
        other robot is placed through the first active loop that links it to one already placed.
        """
        robots = sorted(self._robots.values(), key=lambda r: r.order)
        links = [r for r in self._active_loops() if r.inter_robot]
        est = self._estimate.all()
        placed: dict[Hashable, np.ndarray] = {}  # robot -> T_map_<its current frame>
        root_of: dict[Hashable, Hashable] = {}
        for rob in robots:
            if rob.name in placed:
                continue
            first = rob.kf_ids[0]
            placed[rob.name] = rob.T_odom_body[first] @ inv_T(est[self._key[(rob.name, first)]])
            root_of[rob.name] = rob.name
            frontier = [rob.name]
            while frontier:  # breadth first over the loops, in loop order
                grown = []
                for rec in links:
                    for here, there, T_here_there in (
                        (rec.a, rec.b, rec.T_a_b),
                        (rec.b, rec.a, inv_T(rec.T_a_b)),
                    ):
                        if here[0] in frontier and there[0] not in placed:
                            T_map_there = placed[here[0]] @ est[self._key[here]] @ T_here_there
                            placed[there[0]] = T_map_there @ inv_T(est[self._key[there]])
                            root_of[there[0]] = rob.name
                            grown.append(there[0])
                frontier = grown
        self._estimate.set_all([placed[robot] @ est[key] for key, (robot, _) in enumerate(self._node)])
        self._group_root = root_of
        self._isam = None  # ISAM2 starts over with the full graph

    # ---------------------------------------------------------------- gtsam backend

    def _full_graph(self):
        """All factors: one prior per group, odometry, active loops; and how many are known
        inliers (priors and odometry come first)."""
        import gtsam

        graph = gtsam.NonlinearFactorGraph()
        for rob in self._robots.values():
            if self._group_root[rob.name] == rob.name:
                key = self._key[(rob.name, rob.kf_ids[0])]
                graph.add(self._prior(key, self._estimate[key]))
        for ka, kb, delta, sigmas in self._odom:
            graph.add(self._between(ka, kb, delta, sigmas, robust=False))
        n_known = graph.size()
        active = self._active_loops()
        gnc = self.config.outlier_rejection == "gnc"
        for rec in active:
            graph.add(self._loop_factor(rec, robust=not gnc))
        return graph, n_known, active

    def _values(self, keys, estimate=None):
        import gtsam

        estimate = self._estimate if estimate is None else estimate
        values = gtsam.Values()
        for k in keys:
            values.insert(k, gtsam.Pose3(estimate[k]))
        return values

    def _update_isam2(self) -> None:
        import gtsam

        if self._isam is None:
            params = gtsam.ISAM2Params()
            params.setRelinearizeThreshold(self.config.isam2_relinearize_threshold)
            params.relinearizeSkip = 1
            self._isam = gtsam.ISAM2(params)
            graph = self._full_graph()[0]
            values = self._values(range(len(self._node)), self._estimate.all())
            settle = True
        else:
            graph = gtsam.NonlinearFactorGraph()
            for f in self._new_factors:
                graph.add(f)
            values = self._values(self._new_keys)
            settle = self._loops_changed
        if graph.size() == 0 and values.size() == 0:
            return
        self._isam.update(graph, values)
        if settle:  # let the relinearisation converge after a loop closure
            for _ in range(self.config.isam2_extra_updates):
                self._isam.update()
        self._estimate.from_isam(self._isam)

    def _batch_optimize(self) -> None:
        import gtsam

        if not self._node:
            return
        graph, n_known, active = self._full_graph()
        values = self._values(range(len(self._node)), self._estimate.all())
        if self.config.outlier_rejection == "gnc":
            params = gtsam.GncLMParams()
            params.setKnownInliers(list(range(n_known)))
            loss = gtsam.GncLossType.TLS if self.config.gnc_loss == "tls" else gtsam.GncLossType.GM
            params.setLossType(loss)
            optimizer = gtsam.GncLMOptimizer(graph, values, params)
            result = optimizer.optimize()
            weights = np.asarray(optimizer.getWeights())
            for i, rec in enumerate(active):
                inlier = weights[n_known + i] >= self.config.gnc_inlier_weight
                rec.status = ACTIVE if inlier else OUTLIER
        else:
            params = gtsam.LevenbergMarquardtParams()
            params.setMaxIterations(self.config.lm_max_iterations)
            result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
        self._read(result)

    def _read(self, values) -> None:
        import gtsam

        rows = gtsam.utilities.extractPose3(values)  # (N, 12) by key: R row-major, then t
        if len(rows) != len(self._node):
            raise RuntimeError(f"solution holds {len(rows)} poses for {len(self._node)} keyframes")
        self._estimate.set_all(list(_rows_to_T(rows)))

    # ---------------------------------------------------------------- factors

    def _odom_sigmas(self, delta: np.ndarray) -> np.ndarray:
        c = self.config
        trans_m = float(np.linalg.norm(delta[:3, 3]))
        rot_rad = float(rotation_angle(delta[:3, :3]))
        sigma_t = max(c.odom_trans_min_m, c.odom_trans_per_m * trans_m)
        sigma_r = max(c.odom_rot_min_rad, c.odom_rot_per_rad * rot_rad + c.odom_rot_per_m * trans_m)
        return np.array([sigma_r] * 3 + [sigma_t] * 3)  # gtsam Pose3 tangent: rotation first

    def _prior(self, key: int, T: np.ndarray):
        import gtsam

        noise = gtsam.noiseModel.Isotropic.Sigma(6, self.config.prior_sigma)
        return gtsam.PriorFactorPose3(key, gtsam.Pose3(T), noise)

    def _between(self, ka: int, kb: int, T_a_b: np.ndarray, sigmas: np.ndarray, robust: bool):
        import gtsam

        noise = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, dtype=np.float64))
        if robust and self.config.robust_kernel != "none":
            width = self.config.robust_kernel_width
            kernel = (
                gtsam.noiseModel.mEstimator.Huber.Create(width)
                if self.config.robust_kernel == "huber"
                else gtsam.noiseModel.mEstimator.Cauchy.Create(width)
            )
            noise = gtsam.noiseModel.Robust.Create(kernel, noise)
        return gtsam.BetweenFactorPose3(ka, kb, gtsam.Pose3(T_a_b), noise)

    def _loop_factor(self, rec: GraphLoop, robust: bool = True):
        sigmas = np.array([rec.sigma_rot_rad] * 3 + [rec.sigma_trans_m] * 3)
        return self._between(self._key[rec.a], self._key[rec.b], rec.T_a_b, sigmas, robust)
