"""The multi-robot pose graph on a synthetic world: drifting odometry, true and false loops."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from mrsim.errors import ConfigError
from mrsim.geometry import Rz, exp_so3, inv_T, make_T, relative_T, rotation_angle
from mrsim.metrics import umeyama_alignment
from mrsim.server.pcm import PcmConfig
from mrsim.server.posegraph import (
    ACTIVE,
    OUTLIER,
    PENDING,
    REJECTED,
    MultiRobotPoseGraph,
    PoseGraphConfig,
)

# ------------------------------------------------------------------------------------------
# a small synthetic world shared with test_pcm.py


@dataclass
class World:
    gt: dict[int, np.ndarray]  # robot -> (N, 4, 4) T_world_body
    odom: dict[int, np.ndarray]  # robot -> (N, 4, 4) T_odom_body (drifting; odom frame = start)

    def true_loop(self, a, i, b, j) -> np.ndarray:
        return relative_T(self.gt[a][i], self.gt[b][j])


def make_world(n_robots=3, laps=1.5, step_m=0.5, seed=0, drift=1.0) -> World:
    """Robots circling one 20 x 10 m rectangle, each from its own starting point."""
    rng = np.random.default_rng(seed)
    perimeter = 60.0
    gt, odom = {}, {}
    for r in range(n_robots):
        s = (r * perimeter / n_robots + np.arange(0.0, laps * perimeter, step_m)) % perimeter
        xy = np.stack([_rect(v) for v in s])
        xy += 0.3 * np.column_stack([np.sin(0.7 * s + r), np.cos(0.5 * s + r)])
        heading = np.arctan2(*np.gradient(xy, axis=0).T[::-1])
        T = make_T(Rz(heading), np.column_stack([xy, 1.0 + 0.2 * np.sin(0.3 * s)]))
        gt[r] = T
        # odometry: VIO-like drift, mostly yaw and translation, in the robot's own frame
        yaw_bias = drift * rng.normal(0.0, 0.0015)  # rad per metre
        poses = [np.eye(4)]
        for k in range(1, len(T)):
            delta = relative_T(T[k - 1], T[k])
            dist = np.linalg.norm(delta[:3, 3])
            noise_rot = np.array([0.0005, 0.0005, 0.002]) * rng.normal(size=3) * drift
            noise = make_T(exp_so3(noise_rot + [0.0, 0.0, yaw_bias * dist]), drift * 0.01 * dist * rng.normal(size=3))
            poses.append(poses[-1] @ delta @ noise)
        odom[r] = np.stack(poses)
    return World(gt, odom)


def _rect(s: float) -> np.ndarray:
    if s < 20:
        return np.array([s, 0.0])
    if s < 30:
        return np.array([20.0, s - 20])
    if s < 50:
        return np.array([50 - s, 10.0])
    return np.array([0.0, 60 - s])


def true_loops(world: World, rng, *, inter=True, intra=True, every=4, noise_t=0.02, noise_r=0.005):
    """(a, i, b, j, T_a_b) for keyframes within 1 m and 30 deg of each other, thinned."""
    out = []
    robots = sorted(world.gt)
    for a in robots:
        for b in robots:
            if (a == b and not intra) or (a != b and not inter) or b < a:
                continue
            pa, pb = world.gt[a][:, :3, 3], world.gt[b][:, :3, 3]
            d = np.linalg.norm(pa[:, None] - pb[None], axis=-1)
            ii, jj = np.nonzero(d < 1.0)
            for i, j in zip(ii, jj):
                if a == b and j - i < 40:
                    continue
                if rotation_angle(relative_T(world.gt[a][i], world.gt[b][j])[:3, :3]) > 0.5:
                    continue
                if (i + j) % every:
                    continue
                noise = make_T(exp_so3(rng.normal(0, noise_r, 3)), rng.normal(0, noise_t, 3))
                out.append((a, int(i), b, int(j), world.true_loop(a, i, b, j) @ noise))
    return out


def false_loops(world: World, rng, n: int, *, inter=True):
    """Loops between places far apart, with a plausible small measured transform."""
    out = []
    robots = sorted(world.gt)
    while len(out) < n:
        a, b = rng.choice(robots, size=2, replace=not inter)
        i, j = rng.integers(len(world.gt[a])), rng.integers(len(world.gt[b]))
        if np.linalg.norm(world.gt[a][i, :3, 3] - world.gt[b][j, :3, 3]) < 6.0:
            continue
        Z = make_T(Rz(rng.uniform(-0.4, 0.4)), rng.uniform(-1.0, 1.0, 3))
        out.append((int(a), int(i), int(b), int(j), Z))
    return out


def ate_joint(world: World, estimate: dict) -> float:
    """ATE RMSE after one SE3 alignment of all robots' estimates to the ground truth."""
    keys = sorted(estimate)
    est = np.array([estimate[k][:3, 3] for k in keys])
    gt = np.array([world.gt[r][k][:3, 3] for r, k in keys])
    R, t, _ = umeyama_alignment(est, gt)
    return float(np.sqrt(np.mean(np.sum((est @ R.T + t - gt) ** 2, axis=1))))


def odometry_estimate(world: World, graph: MultiRobotPoseGraph) -> dict:
    """Odometry alone, each robot put in the map by its true start (generous to odometry)."""
    return {
        (r, k): world.gt[r][0] @ world.odom[r][k] for r in world.odom for k in range(len(world.odom[r]))
    }


def run_graph(world: World, loops, config: PoseGraphConfig, optimize_every: int = 0):
    """Interleave the robots' keyframes, add each loop once both its ends exist."""
    graph = MultiRobotPoseGraph(config)
    n = max(len(v) for v in world.odom.values())
    by_step: dict[int, list] = {}
    for loop in loops:
        by_step.setdefault(max(loop[1], loop[3]), []).append(loop)
    ids = []
    for k in range(n):
        for r in sorted(world.odom):
            if k < len(world.odom[r]):
                graph.add_keyframe(r, k, world.odom[r][k])
        for a, i, b, j, Z in by_step.get(k, []):
            ids.append(graph.add_loop(a, i, b, j, Z).loop_id)
        if optimize_every and k % optimize_every == 0:
            graph.optimize()
    graph.optimize()
    return graph, ids


# ------------------------------------------------------------------------------------------
# tests


def test_single_robot_without_loops_reproduces_odometry():
    world = make_world(n_robots=1, laps=0.5)
    graph, _ = run_graph(world, [], PoseGraphConfig())
    for k, T in enumerate(world.odom[0]):
        np.testing.assert_allclose(graph.pose(0, k), T, atol=1e-6)
    np.testing.assert_allclose(graph.correction(0), np.eye(4), atol=1e-6)
    assert graph.groups() == {0: [0]}


@pytest.mark.parametrize("optimizer", ["isam2", "lm"])
def test_loops_merge_robots_and_lower_the_joint_ate(optimizer):
    rng = np.random.default_rng(1)
    world = make_world(seed=1)
    loops = true_loops(world, rng)
    assert sum(a != b for a, _, b, _, _ in loops) > 10
    config = PoseGraphConfig(optimizer=optimizer)
    graph, ids = run_graph(world, loops, config, optimize_every=10)
    assert graph.groups() == {0: [0, 1, 2]}
    assert all(graph.group_of(r) == 0 for r in range(3))
    assert all(graph.loop_status(i) == ACTIVE for i in ids)
    est = graph.optimize()
    ate = ate_joint(world, est)
    ate_odom = ate_joint(world, odometry_estimate(world, graph))
    assert ate_odom > 0.3
    assert ate < 0.1
    assert ate < ate_odom / 4
    # robot 0 keeps its own odometry frame: its first keyframe stays at its odometry pose
    np.testing.assert_allclose(graph.pose(0, 0), world.odom[0][0], atol=1e-3)


def test_each_robot_alone_until_the_first_inter_robot_loop():
    rng = np.random.default_rng(2)
    world = make_world(seed=2)
    intra = true_loops(world, rng, inter=False)
    graph, _ = run_graph(world, intra, PoseGraphConfig())
    assert graph.groups() == {0: [0], 1: [1], 2: [2]}
    for r in range(3):  # each anchored at its own odometry start
        np.testing.assert_allclose(graph.pose(r, 0), np.eye(4), atol=1e-3)

    # the first inter-robot loop between robots 1 and 2: merged, robot 1's frame kept
    config = PoseGraphConfig(outlier_rejection="none")
    graph, _ = run_graph(world, intra, config)
    inter = [lp for lp in true_loops(world, rng, intra=False) if {lp[0], lp[2]} == {1, 2}]
    a, i, b, j, Z = inter[0]
    assert graph.add_loop(a, i, b, j, Z).accepted
    graph.optimize()
    assert graph.groups() == {0: [0], 1: [1, 2]}
    # the two robots now agree with the ground truth about their relative placement
    T_map_a = graph.pose(a, i)
    T_map_b = graph.pose(b, j)
    np.testing.assert_allclose(relative_T(T_map_a, T_map_b), world.true_loop(a, i, b, j), atol=0.1)
    # robot 2's correction maps its odometry into robot 1's frame (the truth, up to drift)
    T_map_odom2 = graph.correction(2)
    T_true = inv_T(world.gt[1][0]) @ world.gt[2][0]  # odom frame of 2 in odom frame of 1
    assert np.linalg.norm(T_map_odom2[:3, 3] - T_true[:3, 3]) < 1.0
    assert rotation_angle(T_map_odom2[:3, :3] @ T_true[:3, :3].T) < 0.1


def test_correction_maps_odometry_to_the_map():
    rng = np.random.default_rng(3)
    world = make_world(seed=3)
    graph, _ = run_graph(world, true_loops(world, rng), PoseGraphConfig())
    for r in range(3):
        last = len(world.odom[r]) - 1
        np.testing.assert_allclose(graph.correction(r) @ world.odom[r][last], graph.pose(r, last), atol=1e-9)


def test_pcm_rejects_false_inter_robot_loops_and_keeps_ate_low():
    rng = np.random.default_rng(4)
    world = make_world(seed=4)
    good = true_loops(world, rng)
    bad = false_loops(world, rng, 15)
    loops = sorted(good + bad, key=lambda lp: max(lp[1], lp[3]))
    bad_set = {id(lp) for lp in bad}
    graph, ids = run_graph(world, loops, PoseGraphConfig(outlier_rejection="pcm"), optimize_every=10)
    status = {id(lp): graph.loop_status(i) for lp, i in zip(loops, ids)}
    assert all(status[id(lp)] in (REJECTED, PENDING) for lp in bad)
    inter_good = [lp for lp in loops if id(lp) not in bad_set and lp[0] != lp[2]]
    assert np.mean([status[id(lp)] == ACTIVE for lp in inter_good]) > 0.9
    assert ate_joint(world, graph.optimize(final=True)) < 0.15


def test_without_defence_false_loops_hurt():
    """The control for the test above: the same false loops, no PCM, no robust kernel."""
    rng = np.random.default_rng(4)
    world = make_world(seed=4)
    loops = sorted(true_loops(world, rng) + false_loops(world, rng, 15), key=lambda lp: max(lp[1], lp[3]))
    config = PoseGraphConfig(outlier_rejection="none", robust_kernel="none", optimizer="lm")
    graph, _ = run_graph(world, loops, config)
    assert ate_joint(world, graph.optimize()) > 0.5


def test_gnc_weighs_out_false_loops():
    rng = np.random.default_rng(5)
    world = make_world(seed=5)
    good = true_loops(world, rng, every=8)
    bad = false_loops(world, rng, 6, inter=False)  # intra-robot false loops: PCM does not see them
    # false loops arrive after the robots have been merged by true ones
    loops = good + [(a, i, b, j, Z) for a, i, b, j, Z in bad]
    config = PoseGraphConfig(outlier_rejection="gnc")
    graph = MultiRobotPoseGraph(config)
    for r in world.odom:
        for k, T in enumerate(world.odom[r]):
            graph.add_keyframe(r, k, T)
    ids = [graph.add_loop(*lp).loop_id for lp in loops]
    est = graph.optimize()
    bad_ids = ids[len(good):]
    assert all(graph.loop_status(i) == OUTLIER for i in bad_ids)
    assert np.mean([graph.loop_status(i) == ACTIVE for i in ids[: len(good)]]) > 0.9
    assert ate_joint(world, est) < 0.15


def test_pcm_waits_for_a_consistent_pair_before_merging():
    rng = np.random.default_rng(6)
    world = make_world(n_robots=2, seed=6)
    inter = [lp for lp in true_loops(world, rng, intra=False)]
    graph = MultiRobotPoseGraph(PoseGraphConfig(pcm=PcmConfig(min_clique_size=2)))
    for r in world.odom:
        for k, T in enumerate(world.odom[r]):
            graph.add_keyframe(r, k, T)
    first = graph.add_loop(*inter[0])
    assert not first.accepted and graph.loop_status(first.loop_id) == PENDING
    assert "pending" in first.reason
    graph.optimize()
    assert graph.groups() == {0: [0], 1: [1]}
    second = graph.add_loop(*inter[len(inter) // 2])
    assert second.accepted and graph.loop_status(first.loop_id) == ACTIVE
    graph.optimize()
    assert graph.groups() == {0: [0, 1]}


def test_pcm_switches_to_a_larger_clique_and_regroups():
    """Two consistent false loops merge the robots first; more true loops take over."""
    rng = np.random.default_rng(7)
    world = make_world(n_robots=2, seed=7)
    a_i, b_j = 10, 30
    # a consistent pair of false loops: both put robot 1's odometry frame 3 m and 0.3 rad off
    offset = make_T(Rz(0.3), [3.0, -2.0, 0.0])
    B = world.odom[1]
    fakes = [
        (0, i, 1, j, world.true_loop(0, i, 1, j) @ inv_T(B[j]) @ offset @ B[j])
        for i, j in ((a_i, b_j), (a_i + 4, b_j + 4))
    ]
    truth = true_loops(world, rng, intra=False)[:8]
    graph = MultiRobotPoseGraph(PoseGraphConfig())
    for r in world.odom:
        for k, T in enumerate(world.odom[r]):
            graph.add_keyframe(r, k, T)
    fake_ids = [graph.add_loop(*lp).loop_id for lp in fakes]
    graph.optimize()
    assert all(graph.loop_status(i) == ACTIVE for i in fake_ids)
    true_ids = [graph.add_loop(*lp).loop_id for lp in truth]
    est = graph.optimize()
    assert all(graph.loop_status(i) == REJECTED for i in fake_ids)
    assert all(graph.loop_status(i) == ACTIVE for i in true_ids)
    # the same estimate as if the false loops had never come
    clean = MultiRobotPoseGraph(PoseGraphConfig())
    for r in world.odom:
        for k, T in enumerate(world.odom[r]):
            clean.add_keyframe(r, k, T)
    for lp in truth:
        clean.add_loop(*lp)
    expected = clean.optimize()
    worst_m = max(np.linalg.norm(est[k][:3, 3] - expected[k][:3, 3]) for k in est)
    assert worst_m < 0.05


def test_keyword_construction_and_bad_names():
    graph = MultiRobotPoseGraph(optimizer="lm", outlier_rejection="gnc", robust_kernel="huber")
    assert graph.config.batch
    with pytest.raises(ConfigError, match="did you mean 'cauchy'"):
        PoseGraphConfig(robust_kernel="cauchi")
    with pytest.raises(ConfigError, match="optimizer"):
        PoseGraphConfig(optimizer="gauss")
    with pytest.raises(TypeError):
        MultiRobotPoseGraph(PoseGraphConfig(), optimizer="lm")


def test_bad_use_is_an_error():
    graph = MultiRobotPoseGraph()
    graph.add_keyframe("r", 0, np.eye(4))
    with pytest.raises(ValueError, match="already"):
        graph.add_keyframe("r", 0, np.eye(4))
    with pytest.raises(ValueError, match="not a keyframe"):
        graph.add_loop("r", 0, "r", 5, np.eye(4))


def test_deterministic():
    def once():
        rng = np.random.default_rng(8)
        world = make_world(seed=8, laps=1.0)
        loops = sorted(true_loops(world, rng) + false_loops(world, rng, 5), key=lambda lp: max(lp[1], lp[3]))
        graph, _ = run_graph(world, loops, PoseGraphConfig(), optimize_every=7)
        return graph.optimize()

    a, b = once(), once()
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
