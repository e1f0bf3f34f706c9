"""``run_scenario(scenario) -> RunResult``: load data, simulate, evaluate, write files."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mrsim.config.scenario import Scenario
from mrsim.errors import ConfigError
from mrsim.results import RunResult

__all__ = ["PreparedRobot", "RunResult", "prepare_robots", "run_scenario", "spawn_rngs"]


@dataclass
class PreparedRobot:
    spec: object
    robot_id: int
    sequence: object
    frames: np.ndarray
    t_data_s: np.ndarray
    T_gt: np.ndarray
    T_odom: np.ndarray
    keyframes: np.ndarray
    features: object


def _open_sequences(sc: Scenario, sources=None) -> list:
    from mrsim.data.sources import open_robot_source

    open_source = open_robot_source if sources is None else sources.sequence
    cache: dict[tuple, object] = {}
    out = []
    for r in sc.robots:
        key = (r.source, r.ground_truth, r.calibration, r.topics)
        if key not in cache:
            cache[key] = open_source(r, base_dir=sc.base_dir, seed=sc.data_seed,
                                     appearance=sc.world.appearance)
        out.append(cache[key])
    return out


def prepare_robots(sc: Scenario, rngs, sources=None) -> list[PreparedRobot]:
    """Per robot: replayed frames, ground truth, causal odometry, keyframe choice, features
    (sequences and stores from ``sources``, a :class:`mrsim.source_memo.SourceMemo`, if given)."""
    from mrsim.robot.features import FeatureStore
    from mrsim.robot.keyframes import check_rate, select_keyframes
    from mrsim.robot.odometry import OdometryModel, simulate_odometry

    model = OdometryModel.preset(sc.odometry.preset)
    if sc.odometry.scale != 1.0:
        import dataclasses

        model = dataclasses.replace(model, **{
            f.name: getattr(model, f.name) * sc.odometry.scale
            for f in dataclasses.fields(model) if f.name != "tilt_tau_s"})
    stores: dict[int, FeatureStore] = {}
    prepared = []
    for i, (r, seq) in enumerate(zip(sc.robots, _open_sequences(sc, sources))):
        check_rate(sc.keyframes, seq.cam0.rate_hz)
        frames = seq.frames_with_ground_truth()
        if len(frames) < 2:
            raise ConfigError(f"robots[{i}].source: {r.source} has fewer than 2 frames with ground truth")
        t_data = seq.frame_t_ns[frames].astype(np.int64)
        t_rel = (t_data - t_data[0]) * 1e-9
        limit = min(x for x in (r.duration_s, _remaining(sc, r), np.inf) if x is not None)
        frames, t_data = frames[t_rel <= limit + 1e-9], t_data[t_rel <= limit + 1e-9]
        if len(frames) < 2:
            raise ConfigError(f"robots[{i}]: nothing to replay before the scenario ends")
        T_gt = seq.ground_truth.poses_at(t_data)
        t_s = t_data * 1e-9
        T_odom = simulate_odometry(model, t_s, T_gt, rngs[i]["odometry"])
        if id(seq) not in stores:
            stores[id(seq)] = (FeatureStore(seq, sc.descriptor, sc.features) if sources is None
                               else sources.store(seq, sc.descriptor, sc.features))
        store = stores[id(seq)]
        kfs = select_keyframes(sc.keyframes, t_s, T_odom, store.camera.T_B_C, store.camera.K)
        prepared.append(PreparedRobot(r, i, seq, frames, t_s, T_gt, T_odom, kfs, store))
    return prepared


def _remaining(sc: Scenario, r) -> float | None:
    if sc.duration_s is None:
        return None
    return max(sc.duration_s - r.start_offset_s, 0.0)


def spawn_rngs(seed: int, n_robots: int) -> tuple[list[dict], dict]:
    """One SeedSequence, spawned into named streams per robot and for the server."""
    root = np.random.SeedSequence(seed)
    robot_ss = root.spawn(n_robots + 1)
    names = ("odometry", "depth", "uplink", "downlink")
    robots = [dict(zip(names, (np.random.default_rng(s) for s in ss.spawn(len(names)))))
              for ss in robot_ss[:n_robots]]
    server = dict(zip(("server", "medium"),
                      (np.random.default_rng(s) for s in robot_ss[n_robots].spawn(2))))
    return robots, server


def run_scenario(sc: Scenario, out_dir: str | Path | None = None, *, quiet: bool = True,
                 workers: int | None = None, feedback=None, sources=None) -> RunResult:
    """Run one scenario: replay the robots' data, simulate robots, links and server, evaluate.

    ``sc`` is a validated :class:`~mrsim.config.scenario.Scenario` (:func:`mrsim.load_scenario`).
    With ``out_dir``, the run's files are written there (``summary.json`` last; see
    docs/ARCHITECTURE.md); a folder that cannot be one (below a regular file, say) is refused
    with a :class:`~mrsim.errors.ConfigError` before anything runs. ``workers``: processes for
    cold feature extraction (default: the CPU count); ``quiet``: no progress on stderr;
    ``feedback``: a ``mrsim.feedback.Feedback`` for stage and progress lines (default none);
    ``sources``: a :class:`mrsim.source_memo.SourceMemo` whose sequences and feature stores
    later runs in this process reuse (a sweep worker's; default: opened for this run only).

    Returns a :class:`~mrsim.results.RunResult`: ``result.summary`` is the typed
    ``summary.json`` (``result.summary.to_dict()`` is the file), ``result.trajectories`` the
    per-robot poses, ``result.loops`` every verified loop. The same scenario and seed give the
    same results.
    """
    from mrsim.evaluate import evaluate
    from mrsim.feedback import Feedback
    from mrsim.prefetch import prefetch_features
    from mrsim.world import simulate

    fb = feedback if feedback is not None else Feedback.silent()
    if out_dir is not None:
        from mrsim.outputs import check_out_dir

        check_out_dir(out_dir)  # a bad folder fails now, not after the simulation
    wall0 = time.perf_counter()
    robot_rngs, server_rngs = spawn_rngs(sc.seed, len(sc.robots))
    prepared = prepare_robots(sc, robot_rngs, sources)  # user errors in the sources surface here
    n_kf = sum(len(p.keyframes) for p in prepared)
    fb.stage(f"{len(prepared)} robots ready ({', '.join(r.source for r in sc.robots)}): "
             f"{sum(len(p.frames) for p in prepared)} frames, {n_kf} keyframes")
    synthetic = [str(r.source).startswith("synthetic:") for r in sc.robots]
    frames_from = "rendering" if all(synthetic) else "reading" if not any(synthetic) else \
        "rendering or reading"
    progress = fb.counter(f"features ({sc.descriptor}, {frames_from} + describing)", "keyframes",
                          note=f" of {n_kf} not in the cache")
    if not prefetch_features(prepared, sc, workers=workers, quiet=quiet, on_progress=progress):
        fb.stage(f"features ({sc.descriptor}): all {n_kf} keyframes in the cache")
    data_s = max(float(p.t_data_s[-1] - p.t_data_s[0]) for p in prepared)
    with fb.working(f"simulating {len(prepared)} robots over {data_s:.0f} s of data"):
        if sc.architecture == "decentralised":  # no server: robots over a mesh (mrsim.decentral)
            from mrsim.decentral.run import simulate_and_evaluate, write_decentral_files

            sim, result = simulate_and_evaluate(sc, prepared, robot_rngs, server_rngs, wall0)
            if out_dir is not None:
                write_decentral_files(Path(out_dir), sim)
        else:
            sim = simulate(sc, prepared, robot_rngs, server_rngs)
            result = evaluate(sc, prepared, sim, wall0)
    if out_dir is not None:
        from mrsim.outputs import write_run

        fb.stage(f"writing {out_dir}")
        write_run(Path(out_dir), sc, prepared, sim, result)
        result = dataclasses.replace(result, out_dir=Path(out_dir))
    return result
