"""Pairwise consistency maximisation: the cycle test, the clique search, the incremental form."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrsim.errors import ConfigError
from mrsim.geometry import Rz, inv_T, make_T
from mrsim.server.pcm import (
    IncrementalMaxClique,
    IncrementalPcm,
    PcmConfig,
    PcmLoop,
    consistency_matrix,
    consistent_set,
    cycle_d2,
    max_clique,
)
from tests.mrsim.server.test_posegraph import false_loops, make_world, true_loops


def _path_m(odom: np.ndarray, k: int) -> float:
    return float(np.linalg.norm(np.diff(odom[: k + 1, :3, 3], axis=0), axis=1).sum())


def _pcm_loops(world, loops) -> list[PcmLoop]:
    return [
        PcmLoop(Z, world.odom[a][i], world.odom[b][j], _path_m(world.odom[a], i), _path_m(world.odom[b], j))
        for a, i, b, j, Z in loops
    ]


def _inter(loops, pair=(0, 1)):
    return [lp for lp in loops if (lp[0], lp[2]) == pair]


def _is_clique(adjacency, nodes) -> bool:
    return all(adjacency[u, v] for u in nodes for v in nodes if u != v)


def _random_graph(rng, n, p):
    upper = np.triu(rng.random((n, n)) < p, 1)
    return upper | upper.T


# ------------------------------------------------------------------------------------------
# the cycle test


def test_perfect_odometry_and_loops_are_consistent():
    world = make_world(n_robots=2, seed=0, drift=0.0)
    loops = _pcm_loops(world, _inter(true_loops(world, np.random.default_rng(0), noise_t=0, noise_r=0)))
    d2 = cycle_d2(loops, loops, PcmConfig())
    assert d2.shape == (len(loops), len(loops))
    assert np.max(d2) < 1e-12


def test_the_test_ignores_each_robots_frame():
    """Moving robot b's whole odometry (and its loops' ends) to another frame changes nothing."""
    world = make_world(n_robots=2, seed=1)
    raw = _inter(true_loops(world, np.random.default_rng(1))) + _inter(
        false_loops(world, np.random.default_rng(2), 20)
    )
    loops = _pcm_loops(world, raw)
    G = make_T(Rz(1.2), [5.0, -3.0, 0.5])
    moved = [PcmLoop(lp.T_a_b, lp.T_oa_a, G @ lp.T_ob_b, lp.path_a_m, lp.path_b_m) for lp in loops]
    np.testing.assert_allclose(cycle_d2(moved, moved, PcmConfig()), cycle_d2(loops, loops, PcmConfig()), atol=1e-6)


def test_true_loops_consistent_false_ones_not():
    rng = np.random.default_rng(3)
    world = make_world(n_robots=2, seed=3)
    good = _pcm_loops(world, _inter(true_loops(world, rng))[::4])
    bad = _pcm_loops(world, [lp for lp in false_loops(world, rng, 60) if lp[0] == 0 and lp[2] == 1])
    adjacency = consistency_matrix(good + bad, PcmConfig())
    n = len(good)
    assert adjacency[:n, :n].sum() == n * (n - 1)  # every true pair passes
    assert adjacency[:n, n:].mean() < 0.05  # false loops agree with almost no true one
    keep = consistent_set(good + bad, PcmConfig())
    assert keep == list(range(n))


def test_sigmas_widen_the_test():
    world = make_world(n_robots=2, seed=4)
    rng = np.random.default_rng(4)
    lp = _inter(true_loops(world, rng))[0]
    Z = lp[4]
    off = Z @ make_T(Rz(0.05), [0.4, 0.0, 0.0])  # 40 cm off
    ref = _pcm_loops(world, [lp])[0]
    args = (ref.T_oa_a, ref.T_ob_b, ref.path_a_m, ref.path_b_m)
    base = PcmLoop(Z, *args, 0.02, 0.01)
    tight = PcmLoop(off, *args, 0.02, 0.01)
    loose = PcmLoop(off, *args, 1.0, 0.2)
    config = PcmConfig()
    assert cycle_d2([base], [tight], config)[0, 0] > config.threshold
    assert cycle_d2([base], [loose], config)[0, 0] < config.threshold
    # loops without sigmas of their own take the config's
    default = PcmLoop(off, *args)
    wide = PcmConfig(loop_sigma_trans_m=1.0, loop_sigma_rot_rad=0.2)
    assert cycle_d2([base], [default], wide)[0, 0] < config.threshold < cycle_d2([base], [tight], wide)[0, 0]


def test_config_is_validated():
    with pytest.raises(ConfigError, match="chi2_p"):
        PcmConfig(chi2_p=1.5)
    with pytest.raises(ConfigError, match="min_clique_size"):
        PcmConfig(min_clique_size=0)
    assert 16.0 < PcmConfig(chi2_p=0.99).threshold < 17.0  # chi-square, 6 dof


# ------------------------------------------------------------------------------------------
# maximum clique


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 28), st.floats(0.05, 0.95), st.integers(0, 2**32 - 1))
def test_max_clique_matches_networkx(n, p, seed):
    adjacency = _random_graph(np.random.default_rng(seed), n, p)
    found = max_clique(adjacency)
    assert _is_clique(adjacency, found)
    graph = nx.from_numpy_array(adjacency.astype(int))
    size = nx.max_weight_clique(graph, weight=None)[1] if n else 0
    assert len(found) == size


def test_lower_bound_and_budget():
    rng = np.random.default_rng(5)
    adjacency = _random_graph(rng, 40, 0.6)
    best = max_clique(adjacency)
    assert max_clique(adjacency, lower_bound=len(best)) == []
    assert max_clique(adjacency, lower_bound=len(best) - 1) == best
    partial = max_clique(adjacency, budget=3)  # stops early, still returns a clique
    assert _is_clique(adjacency, partial) and 1 <= len(partial) <= len(best)


def test_dense_banded_graph_is_solved():
    """Loops consistent only with neighbours in time: many overlapping cliques (it hung
    networkx's search); the band's width is the answer."""
    n, width = 300, 25
    idx = np.arange(n)
    adjacency = (np.abs(idx[:, None] - idx[None, :]) < width) & ~np.eye(n, dtype=bool)
    found = max_clique(adjacency)
    assert len(found) == width and _is_clique(adjacency, found)


# ------------------------------------------------------------------------------------------
# incremental


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 25), st.floats(0.1, 0.9), st.integers(0, 2**32 - 1))
def test_incremental_clique_is_maximum_at_every_step(n, p, seed):
    adjacency = _random_graph(np.random.default_rng(seed), n, p)
    cliques = IncrementalMaxClique()
    for v in range(n):
        best = cliques.add(np.flatnonzero(adjacency[v, :v]))
        sub = adjacency[: v + 1, : v + 1]
        assert _is_clique(sub, best)
        assert len(best) == len(max_clique(sub))
    assert len(cliques) == n


def test_incremental_clique_checks_its_input():
    cliques = IncrementalMaxClique()
    cliques.add([])
    with pytest.raises(ValueError, match="earlier nodes"):
        cliques.add([1])


def test_incremental_on_loops_rejects_false_ones():
    rng = np.random.default_rng(6)
    world = make_world(n_robots=2, seed=6)
    good = _inter(true_loops(world, rng))[::3]
    bad = [lp for lp in false_loops(world, rng, 40) if (lp[0], lp[2]) == (0, 1)]
    order = rng.permutation(len(good) + len(bad))
    raw = [(good + bad)[i] for i in order]
    is_bad = np.array([i >= len(good) for i in order])
    pcm = IncrementalPcm(PcmConfig())
    for loop in _pcm_loops(world, raw):
        pcm.add(loop)
    accepted = np.zeros(len(raw), dtype=bool)
    accepted[pcm.accepted] = True
    assert not np.any(accepted & is_bad)
    assert np.all(accepted[~is_bad])
    assert sorted(pcm.accepted) == consistent_set(_pcm_loops(world, raw), PcmConfig())


def test_min_clique_size_holds_back_a_lone_loop():
    world = make_world(n_robots=2, seed=7)
    loops = _pcm_loops(world, _inter(true_loops(world, np.random.default_rng(7))))
    pcm = IncrementalPcm(PcmConfig(min_clique_size=3))
    assert pcm.add(loops[0]) == []
    assert pcm.add(loops[5]) == []
    assert pcm.add(loops[10]) == [0, 1, 2]
    assert len(pcm) == 3


def test_alignment_implied_by_a_loop():
    """The docstring's identity: M = T_oa_a Z inv(T_ob_b) maps b's odometry frame into a's."""
    world = make_world(n_robots=2, seed=8, drift=0.0)
    a, i, b, j, Z = _inter(true_loops(world, np.random.default_rng(8), noise_t=0, noise_r=0))[0]
    M = world.odom[a][i] @ Z @ inv_T(world.odom[b][j])
    truth = inv_T(world.gt[a][0]) @ world.gt[b][0]  # odom frames start at the first poses
    np.testing.assert_allclose(M, truth, atol=1e-9)
