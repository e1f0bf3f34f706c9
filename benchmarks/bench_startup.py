"""Time the robots' side of a warm run, stage by stage, in a fresh interpreter.

    python benchmarks/bench_startup.py scenarios/mh123.yaml [--repeats 3]

What ``mrsim run`` does before and around the server, on a warm cache: importing what a run
imports at start (the CLI, runner, world and server modules; gtsam is the server's, imported
when its pose graph starts, and not counted), loading the scenario, opening the robots'
sequences, preparing them (opening them again, ground truth, odometry, keyframes, feature
stores), and reading back every keyframe's features and encoding its message as the robots do. Each repeat is a new
Python process (import times are only real in a fresh one); the figures printed are the
median over repeats, in seconds, with torch's and gtsam's presence after the imports (torch
must not be imported when features are cached). The server, the links and the outputs are
left out: ``bench_run.py`` times a whole run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import mrsim.cli.run, mrsim.runner, mrsim.world, mrsim.server.process  # what a run imports
from mrsim.config.scenario import load_scenario
t_import = time.perf_counter()
sc = load_scenario(sys.argv[1])
from mrsim.runner import _open_sequences, prepare_robots, spawn_rngs
t_load = time.perf_counter()
_open_sequences(sc)
t_open = time.perf_counter()
rngs, _ = spawn_rngs(sc.seed, len(sc.robots))
prepared = prepare_robots(sc, rngs)
t_prepare = time.perf_counter()
import numpy as np
from mrsim.messages import KeyframeMessage
from mrsim.robot.features import noisy_points3d
n = 0
for p in prepared:
    K, rng = p.features.camera.K, np.random.default_rng(0)
    for kf in p.keyframes:
        f = p.features.get(int(p.frames[kf]))
        pts = noisy_points3d(f, K, sc.features, rng)
        KeyframeMessage(p.robot_id, n, 0, p.T_odom[kf], f.keypoints_xy, pts, f.descriptors,
                        0, 64).encode()
        n += 1
t_features = time.perf_counter()
print(json.dumps({"imports": t_import - t0, "scenario": t_load - t_import,
                  "open sequences": t_open - t_load, "prepare robots": t_prepare - t_open,
                  "keyframes read+encoded": t_features - t_prepare, "total": t_features - t0,
                  "keyframes": n, "torch imported": "torch" in sys.modules,
                  "gtsam imported": "gtsam" in sys.modules}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    runs = [json.loads(subprocess.run([sys.executable, "-c", _CHILD, a.scenario], check=True,
                                      capture_output=True, text=True).stdout)
            for _ in range(a.repeats)]
    for name, v in runs[0].items():
        if isinstance(v, float):
            print(f"{name:24s} {statistics.median(r[name] for r in runs):7.3f} s")
        else:
            print(f"{name:24s} {v}")


if __name__ == "__main__":
    main()
