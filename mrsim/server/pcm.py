"""Pairwise consistency maximisation (PCM; Mangelson et al. ICRA 2018, as in DOOR-SLAM and
Kimera-Multi): the outlier defence for inter-robot loop closures.

Take two loops between robots a and b: loop p joins a's keyframe i to b's keyframe j with the
measured ``Z_p = T_ai_bj``, loop q joins k to l. Walking the cycle

    b_j --inv(Z_p)--> a_i --odometry of a--> a_k --Z_q--> b_l --odometry of b--> b_j

must bring us back to where we started. Both loops are consistent when the cycle's residual is
small against its uncertainty (two loop measurements plus odometry drift that grows with the
distance travelled between the keyframes): a chi-square test with 6 degrees of freedom. The
largest set of mutually consistent loops is the maximum clique of the consistency graph; loops
outside it are rejected.

Equivalently every loop implies an alignment of b's odometry frame in a's,
``M_p = T_oa_ai @ Z_p @ inv(T_ob_bj)``, and the cycle is ``inv(T_ob_bj) @ inv(M_p) @ M_q @ T_ob_bj``.
Pure numpy; the maximum clique is found by branch and bound on bitsets (networkx's search
is the reference in the tests, but far too slow on dense consistency graphs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrsim.errors import ConfigError
from mrsim.geometry import inv_T, rotation_angle


@dataclass(frozen=True)
class PcmConfig:
    """Thresholds of the consistency test.

    The odometry's drift over a distance D travelled between the two keyframes of a robot:
    rotation ``drift_rot_rad_per_m * D``; translation ``drift_trans_per_m * D`` plus the lever
    of that rotation error, ``drift_rot_rad_per_m * D^2 / 2`` (VIO yaw drift bends the path),
    plus floors. Loops that carry no sigmas of their own use ``loop_sigma_*``. A clique is
    accepted once it holds ``min_clique_size`` loops.
    """

    chi2_p: float = 0.99
    drift_trans_per_m: float = 0.02
    drift_rot_rad_per_m: float = 0.002
    floor_trans_m: float = 0.05
    floor_rot_rad: float = 0.01
    loop_sigma_trans_m: float = 0.1
    loop_sigma_rot_rad: float = 0.03
    min_clique_size: int = 2

    def __post_init__(self) -> None:
        if not 0.0 < self.chi2_p < 1.0:
            raise ConfigError(f"pcm.chi2_p must be in (0, 1), got {self.chi2_p}")
        for name in ("drift_trans_per_m", "drift_rot_rad_per_m"):
            if getattr(self, name) < 0:
                raise ConfigError(f"pcm.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("floor_trans_m", "floor_rot_rad", "loop_sigma_trans_m", "loop_sigma_rot_rad"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"pcm.{name} must be > 0, got {getattr(self, name)}")
        if self.min_clique_size < 1:
            raise ConfigError(f"pcm.min_clique_size must be >= 1, got {self.min_clique_size}")

    @property
    def threshold(self) -> float:
        """The chi-square bound on the squared Mahalanobis distance (6 dof)."""
        from scipy.special import chdtri  # inverse survival function of chi-square

        return float(chdtri(6, 1.0 - self.chi2_p))


@dataclass(frozen=True, eq=False)
class PcmLoop:
    """One loop between robots a and b, with the odometry of both ends.

    ``T_a_b`` maps robot b's body at its keyframe into robot a's body at its keyframe;
    ``T_oa_a`` / ``T_ob_b`` are those keyframes' odometry poses and ``path_a_m`` / ``path_b_m``
    the odometry path length from each robot's start to them. Sigmas None: the config's.
    """

    T_a_b: np.ndarray
    T_oa_a: np.ndarray
    T_ob_b: np.ndarray
    path_a_m: float
    path_b_m: float
    sigma_trans_m: float | None = None
    sigma_rot_rad: float | None = None


def _stack(loops: list[PcmLoop], config: PcmConfig):
    Z = np.stack([lp.T_a_b for lp in loops]).astype(np.float64)
    A = np.stack([lp.T_oa_a for lp in loops]).astype(np.float64)
    B = np.stack([lp.T_ob_b for lp in loops]).astype(np.float64)
    path_a = np.array([lp.path_a_m for lp in loops], dtype=np.float64)
    path_b = np.array([lp.path_b_m for lp in loops], dtype=np.float64)
    sig_t = np.array(
        [config.loop_sigma_trans_m if lp.sigma_trans_m is None else lp.sigma_trans_m for lp in loops]
    )
    sig_r = np.array(
        [config.loop_sigma_rot_rad if lp.sigma_rot_rad is None else lp.sigma_rot_rad for lp in loops]
    )
    M = A @ Z @ inv_T(B)  # the alignment T_oa_ob each loop implies
    return M, B, path_a, path_b, sig_t, sig_r


def cycle_d2(loops_p: list[PcmLoop], loops_q: list[PcmLoop], config: PcmConfig) -> np.ndarray:
    """Squared Mahalanobis distance (P, Q) of the cycle of every pair (p, q) of loops."""
    if not loops_p or not loops_q:
        return np.zeros((len(loops_p), len(loops_q)))
    Mp, Bp, pa_p, pb_p, st_p, sr_p = _stack(loops_p, config)
    Mq, _, pa_q, pb_q, st_q, sr_q = _stack(loops_q, config)
    # cycle C = inv(B_p) inv(M_p) M_q B_p, for all pairs at once: (P, Q, 4, 4)
    C = inv_T(Bp)[:, None] @ inv_T(Mp)[:, None] @ Mq[None, :] @ Bp[:, None]
    err_t = np.linalg.norm(C[..., :3, 3], axis=-1)
    err_r = rotation_angle(C[..., :3, :3])
    dist_a = np.abs(pa_p[:, None] - pa_q[None, :])
    dist_b = np.abs(pb_p[:, None] - pb_q[None, :])
    var_t = st_p[:, None] ** 2 + st_q[None, :] ** 2 + config.floor_trans_m**2
    var_r = sr_p[:, None] ** 2 + sr_q[None, :] ** 2 + config.floor_rot_rad**2
    for dist in (dist_a, dist_b):
        rot = config.drift_rot_rad_per_m * dist
        var_t = var_t + (config.drift_trans_per_m * dist) ** 2 + (0.5 * rot * dist) ** 2
        var_r = var_r + rot**2
    # an isotropic 3-D error of variance var per axis: |e|^2 / var is chi-square with 3 dof
    return err_t**2 / var_t + err_r**2 / var_r


def consistency_matrix(loops: list[PcmLoop], config: PcmConfig) -> np.ndarray:
    """Boolean (N, N) adjacency: loops i and j pass the test (symmetrised; diagonal False)."""
    d2 = cycle_d2(loops, loops, config)
    ok = (d2 < config.threshold) & (d2.T < config.threshold)
    np.fill_diagonal(ok, False)
    return ok


class _Budget(Exception):
    """The clique search ran out of expansions."""


def max_clique(adjacency: np.ndarray, *, lower_bound: int = 0, budget: int = 200_000) -> list[int]:
    """Indices (ascending) of a maximum clique larger than ``lower_bound``, or [] if none.

    Branch and bound with a greedy-colouring bound (Tomita's MCQ) on integer bitsets. Exact
    unless ``budget`` expansions run out; then the largest clique found so far (deterministic).
    Dense consistency graphs with many overlapping cliques are exactly where a plain
    enumeration blows up.
    """
    adjacency = np.asarray(adjacency, dtype=bool)
    n = len(adjacency)
    if n == 0:
        return []
    degree = adjacency.sum(axis=1)
    order = sorted(range(n), key=lambda v: (-int(degree[v]), v))  # bit i = node order[i]
    pos = {v: i for i, v in enumerate(order)}
    nbr = [0] * n
    for v in range(n):
        bits = 0
        for u in np.flatnonzero(adjacency[v]).tolist():
            if u != v:
                bits |= 1 << pos[u]
        nbr[pos[v]] = bits
    best: list[int] = []
    best_len = max(int(lower_bound), 0)
    greedy, candidates = [], (1 << n) - 1  # a first clique, so that a cut-short search has one
    while candidates:
        v = (candidates & -candidates).bit_length() - 1
        greedy.append(v)
        candidates &= nbr[v]
    if len(greedy) > best_len:
        best, best_len = greedy, len(greedy)
    expansions = 0

    def colour_sort(P: int) -> tuple[list[int], list[int]]:
        vertices, colours = [], []
        colour, uncoloured = 0, P
        while uncoloured:
            colour += 1
            Q = uncoloured
            while Q:
                v = (Q & -Q).bit_length() - 1
                Q &= ~nbr[v] & ~(1 << v)
                uncoloured &= ~(1 << v)
                vertices.append(v)
                colours.append(colour)
        return vertices, colours

    def expand(R: list[int], P: int) -> None:
        nonlocal best, best_len, expansions
        expansions += 1
        if expansions > budget:
            raise _Budget
        vertices, colours = colour_sort(P)
        for i in range(len(vertices) - 1, -1, -1):
            if len(R) + colours[i] <= best_len:
                return
            v = vertices[i]
            P_v = P & nbr[v]
            if P_v:
                expand(R + [v], P_v)
            elif len(R) + 1 > best_len:
                best, best_len = R + [v], len(R) + 1
            P &= ~(1 << v)

    try:
        expand([], (1 << n) - 1)
    except _Budget:
        pass
    return sorted(order[i] for i in best)


def consistent_set(loops: list[PcmLoop], config: PcmConfig) -> list[int]:
    """The loops to keep: a maximum clique of mutually consistent loops, or [] if too small."""
    best = max_clique(consistency_matrix(loops, config))
    return best if len(best) >= config.min_clique_size else []


class IncrementalMaxClique:
    """A maximum clique kept up to date as nodes arrive with their edges to earlier nodes.

    A larger clique after adding v must contain v, so it is the best clique of v's neighbours
    plus v; if v is adjacent to every node of the current best clique, that is simply the old
    clique plus v (the usual case for true loops), otherwise a clique search runs on v's
    neighbourhood only, for cliques larger than the current one. Ties keep the old clique.
    """

    def __init__(self) -> None:
        self._neighbours: list[set[int]] = []
        self.best: list[int] = []

    def __len__(self) -> int:
        return len(self._neighbours)

    def add(self, neighbours) -> list[int]:
        """Add node ``len(self)`` adjacent to the earlier ``neighbours``; returns the best clique."""
        v = len(self._neighbours)
        nbrs = {int(u) for u in neighbours}
        if any(not 0 <= u < v for u in nbrs):
            raise ValueError(f"neighbours of node {v} must be earlier nodes, got {sorted(nbrs)}")
        self._neighbours.append(nbrs)
        for u in nbrs:
            self._neighbours[u].add(v)
        if set(self.best) <= nbrs:
            self.best = sorted(self.best + [v])
        elif len(nbrs) + 1 > len(self.best):
            sub = sorted(nbrs)
            adjacency = np.array([[b in self._neighbours[a] for b in sub] for a in sub], dtype=bool)
            found = max_clique(adjacency, lower_bound=len(self.best) - 1)
            if found:
                self.best = sorted([sub[i] for i in found] + [v])
        return list(self.best)


class IncrementalPcm:
    """PCM for loops arriving one by one between one pair of robots: each new loop is tested
    against the earlier ones only, and an :class:`IncrementalMaxClique` keeps the best set."""

    def __init__(self, config: PcmConfig):
        self.config = config
        self.loops: list[PcmLoop] = []
        self._cliques = IncrementalMaxClique()

    def __len__(self) -> int:
        return len(self.loops)

    def add(self, loop: PcmLoop) -> list[int]:
        """Add a loop; returns the accepted loops (indices in insertion order) afterwards."""
        nbrs: list[int] = []
        if self.loops:
            d2_new_old = cycle_d2([loop], self.loops, self.config)[0]
            d2_old_new = cycle_d2(self.loops, [loop], self.config)[:, 0]
            ok = (d2_new_old < self.config.threshold) & (d2_old_new < self.config.threshold)
            nbrs = np.flatnonzero(ok).tolist()
        self.loops.append(loop)
        self._cliques.add(nbrs)
        return self.accepted

    @property
    def accepted(self) -> list[int]:
        best = self._cliques.best
        return list(best) if len(best) >= self.config.min_clique_size else []
