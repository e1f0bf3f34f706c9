"""Shared pieces of the sweep, plot and report tests (no tests here).

A tiny scenario, sweep files and a fake runner.
The fake runner stands in for :func:`mrsim.runner.run_scenario`: it writes the files of a run
and returns a summary with the contract's keys, with values that depend on the configuration
(so that tables and plots have something to show). Special seeds make it misbehave:
13 raises, 66 kills its own process; ``FAKE_RUN_SLEEP_S`` slows every run down (after it
has written a first file) and ``FAKE_RUN_MARK_DIR`` gets an empty file ``<run id>-<pid>`` as
each run starts.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

SCENARIO_YAML = """\
name: tinyfake
descriptor: brief256
keyframes: {rate_hz: 4}
robots:
  - {name: a, source: "synthetic:MH_01"}
  - {name: b, source: "synthetic:MH_02"}
"""

RATES_BPS = {"32kbps": 32e3, "64kbps": 64e3, "128kbps": 128e3, "512kbps": 512e3,
             "2Mbps": 2e6, "unlimited": float("inf")}
BITS = {"brief256": 256, "orb256": 256, "sift128": 4096}


# A 2 x 3 x 2 sweep of tiny.yaml that several sweep tests share.
GRID = """\
base: tiny.yaml
axes:
  descriptor: [orb256, brief256]
  link: [64kbps, 512kbps, unlimited]
  seed: [1, 2]
"""


@pytest.fixture(autouse=True)
def _links_checked_only_when_netmodels_exists(monkeypatch):
    """Until netmodels exports ``parse_link``, tests take it from ``netmodels.spec``."""
    install_netmodels_shim(monkeypatch)


def install_netmodels_shim(monkeypatch=None) -> None:
    """Expose ``netmodels.parse_link`` from its module while the package does not export it."""
    import netmodels

    if hasattr(netmodels, "parse_link"):
        return
    from netmodels.spec import parse_link

    if monkeypatch is None:
        netmodels.parse_link = parse_link
    else:
        monkeypatch.setattr(netmodels, "parse_link", parse_link, raising=False)


def write_scenario(folder: Path, text: str = SCENARIO_YAML, name: str = "tiny.yaml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def write_sweep(folder: Path, body: str, name: str = "sweep.yaml") -> Path:
    write_scenario(folder)
    path = folder / name
    path.write_text(body)
    return path


def fake_runner(scenario, out_dir: Path) -> dict:
    seed = scenario.seed
    if seed == 13:
        raise RuntimeError("fake failure for seed 13")
    if seed == 66:
        os.kill(os.getpid(), signal.SIGKILL)
    (out_dir / "messages.csv").write_text("robot,kind,id,size_bytes,t_sent_s,t_delivered_s\n")
    if os.environ.get("FAKE_RUN_MARK_DIR"):  # "run <hash> started in process <pid>"
        mark = Path(os.environ["FAKE_RUN_MARK_DIR"]) / f"{scenario.config_hash()}-{os.getpid()}"
        mark.write_text("")
    time.sleep(float(os.environ.get("FAKE_RUN_SLEEP_S", "0")))
    spec = scenario.network.uplink
    rate_bps = RATES_BPS.get(spec.split(",")[0], 1e6)
    bits = BITS.get(scenario.descriptor, 64)
    rate_hz = scenario.keyframes.rate_hz
    demand_bps = rate_hz * 150 * (bits + 160) + rate_hz * 500 * (bits + 64)
    ratio = min(1.0, rate_bps / demand_bps)
    noise = 0.003 * ((seed * 7919) % 11)
    robots = []
    for i, robot in enumerate(scenario.robots):
        kfs = int(20 * rate_hz)
        robots.append({
            "name": robot.name, "sequence": robot.source.split(":")[-1],
            "ate_rmse_m": 0.05 + 0.1 * (1 - ratio) + noise + 0.01 * i,
            "ate_rmse_m_online": 0.08 + 0.15 * (1 - ratio) + noise,
            "ate_rmse_m_odom": 0.2 + noise, "keyframes": kfs,
            "keyframes_delivered": round(kfs * ratio),
            "uplink_bytes": int(min(rate_bps, demand_bps) * 20 / 8),
            "uplink_kbps": min(rate_bps, demand_bps) / 1e3, "downlink_bytes": 1000,
            "loops_intra": 2, "loops_inter": int(3 * ratio), "loops_rejected": 1,
            "loops_false": 0, "mean_delivery_latency_s": 0.05 + 0.5 * (1 - ratio),
        })
    summary = {
        "scenario": scenario.name, "descriptor": scenario.descriptor,
        "link": {"spec": spec}, "seed": seed, "dataset_source": "synthetic",
        "sim_duration_s": 20.0, "wall_s": 0.01,
        "ate_rmse_m_joint": 0.06 + 0.12 * (1 - ratio) + noise,
        "ate_rmse_m_joint_odom": 0.22 + noise,
        "ate_rmse_m_joint_online": 0.09 + 0.16 * (1 - ratio) + noise,
        "keyframe_rate_hz": rate_hz, "descriptor_bits": bits, "robots": robots,
    }
    (out_dir / "summary.json").write_text(json.dumps(summary))
    return summary


def write_fake_run(out_dir: Path, *, robots=("r1", "r2"), duration_s: float = 20.0,
                   seed: int = 0, with_false_loop: bool = True) -> Path:
    """A run folder with every file ``mrsim run`` writes, made up but plausible: robots circle
    overlapping rings, odometry drifts in its own frame, a few messages are lost or never sent,
    loops close (intra, inter, one false), and the link timeline counts the bytes."""
    import numpy as np

    from mrsim.data.tum import write_tum

    rng = np.random.default_rng(seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "trajectories").mkdir(exist_ok=True)
    t = np.arange(0.0, duration_s, 0.05)
    t_epoch = 1403636580.0 + t
    ident = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    kf_rows, msg_rows, summaries, gt = [], [], [], {}
    for i, name in enumerate(robots):
        w = 2 * np.pi * 1.3 / duration_s
        xyz = np.column_stack([4 * i + 3 * np.cos(w * t + i), 3 * np.sin(w * t + i), 1 + 0 * t])
        gt[name] = xyz
        yaw = 0.4 + i
        R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        drift = np.cumsum(rng.normal(0, 0.01, (len(t), 3)), axis=0) * [1, 1, 0.1]
        odom = (xyz - xyz[0] + drift) @ R.T
        final = xyz + rng.normal(0, 0.02, xyz.shape)
        online = xyz + drift * 0.5
        for kind, pos in (("gt", xyz), ("odom", odom), ("online", online), ("final", final)):
            write_tum(out_dir / "trajectories" / f"{name}_{kind}.tum", t_epoch, pos, ident)
        for k, tk in enumerate(np.arange(0.0, duration_s, 0.25)):
            p = xyz[int(tk / 0.05)]
            sent = k % 7 != 6
            lost = sent and k % 11 == 10
            t_sent = tk + 0.01 if sent else None
            t_deliv = t_sent + 0.05 + 1.2 * rng.random() if sent and not lost else None
            outcome = "delivered" if t_deliv else ("lost" if sent else "dropped-by-sender")
            kf_rows.append((name, k, 4 * k, tk, int(sent), int(bool(t_deliv)), *p))
            msg_rows.append((name, "keyframe", k, 28000, t_sent, t_deliv, outcome))
        for k, tc in enumerate(np.arange(2.0, duration_s, 2.0)):
            msg_rows.append((name, "correction", k, 90, tc, tc + 0.02, "delivered"))
        summaries.append({
            "name": name, "sequence": f"MH_0{i + 1}", "ate_rmse_m": 0.03 + 0.01 * i,
            "ate_rmse_m_online": 0.08, "ate_rmse_m_odom": 0.2, "keyframes": 80,
            "keyframes_delivered": 62, "uplink_bytes": 1_900_000, "uplink_kbps": 760.0,
            "downlink_bytes": 810, "loops_intra": 2, "loops_inter": 2, "loops_rejected": 1,
            "loops_false": int(with_false_loop and i == 1), "mean_delivery_latency_s": 0.65,
        })
    kf_csv = "robot,kf_id,frame_index,t_s,sent,delivered,gt_x,gt_y,gt_z\n" + "".join(
        f"{r},{k},{f},{tk:.3f},{s},{d},{x:.4f},{y:.4f},{z:.4f}\n"
        for r, k, f, tk, s, d, x, y, z in kf_rows)
    (out_dir / "keyframes.csv").write_text(kf_csv)

    def num(v):
        return "" if v is None else f"{v:.6f}"

    (out_dir / "messages.csv").write_text(
        "robot,kind,id,size_bytes,t_sent_s,t_delivered_s,outcome\n" + "".join(
            f"{r},{k},{i},{s},{num(a)},{num(b)},{o}\n" for r, k, i, s, a, b, o in msg_rows))
    loops = ["t_s,robot_a,kf_a,robot_b,kf_b,kind,inliers,accepted,reason,true_loop"]
    a, b = robots[0], robots[1 if len(robots) > 1 else 0]
    pos = {(r, k): np.array(p) for r, k, _, _, _, _, *p in kf_rows}
    n_kf = int(duration_s / 0.25)
    near = sorted((float(np.linalg.norm(pos[a, i] - pos[b, j])), i, j)
                  for i in range(0, n_kf, 3) for j in range(0, n_kf, 3) if j > i + 8)
    (_, i1, j1), (_, i2, j2) = near[0], next(n for n in near if abs(n[1] - near[0][1]) > 10)
    loops += [f"16.0,{a},3,{a},63,intra,80,1,ok,1", f"17.0,{b},5,{b},67,intra,75,1,ok,1",
              f"{j1 * 0.25 + 0.5},{a},{i1},{b},{j1},inter,60,1,ok,1",
              f"{j2 * 0.25 + 0.5},{a},{i2},{b},{j2},inter,55,1,ok,1",
              f"13.0,{a},12,{b},40,inter,12,0,too few inliers,0"]
    if with_false_loop:
        loops.append(f"14.0,{a},0,{b},50,inter,31,1,ok,0")
    (out_dir / "loops.csv").write_text("\n".join(loops) + "\n")
    timeline = ["robot,direction,t_s,queue_bytes,offered_bytes,delivered_bytes,dropped_bytes"]
    for name in robots:
        mine = [m for m in msg_rows if m[0] == name and m[4] is not None]
        for direction, kind in (("up", "keyframe"), ("down", "correction")):
            ms = [m for m in mine if m[1] == kind]
            for ts in np.arange(0.0, duration_s + 0.01, 0.5):
                offered = sum(m[3] for m in ms if m[4] <= ts)
                delivered = sum(m[3] for m in ms if m[5] is not None and m[5] <= ts)
                dropped = sum(m[3] for m in ms if m[5] is None and m[4] + 0.5 <= ts)
                timeline.append(f"{name},{direction},{ts:.2f},{offered - delivered - dropped},"
                                f"{offered},{delivered},{dropped}")
    (out_dir / "link_timeline.csv").write_text("\n".join(timeline) + "\n")
    summary = {
        "scenario": "fake", "descriptor": "brief256", "descriptor_bits": 256,
        "link": {"spec": "1Mbps", "rate_bps": 1e6}, "send_policy": "latest-only",
        "keyframe_rate_hz": 4.0, "seed": seed, "dataset_source": "synthetic",
        "sim_duration_s": duration_s, "wall_s": 1.5, "ate_rmse_m_joint": 0.035,
        "ate_rmse_m_joint_odom": 0.21, "ate_rmse_m_joint_online": 0.09, "loops_accepted": 5,
        "loops_true": 4, "loops_false": 1, "loops_rejected": 1, "robots": summaries,
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return out_dir


def assert_same_run_files(a: Path, b: Path) -> None:
    """Every file of two run folders byte-identical, but wall times (summary.json's wall_s)
    and where it ran: a sweep's run.json (host, pid, wall_s) has its own keys compared."""
    import re

    names = sorted(p.relative_to(a).as_posix() for p in a.rglob("*") if p.is_file())
    assert names == sorted(p.relative_to(b).as_posix() for p in b.rglob("*") if p.is_file())
    assert "summary.json" in names
    if "run.json" in names:
        names.remove("run.json")
        x, y = (json.loads((d / "run.json").read_text()) for d in (a, b))
        for key in ("run", "point", "label", "scenario", "assets", "project"):
            assert x[key] == y[key], key
    for name in names:
        x, y = (a / name).read_bytes(), (b / name).read_bytes()
        if name.endswith("summary.json"):
            wall = re.compile(rb'"wall_s": [0-9.eE+-]+')
            assert len(wall.findall(x)) == 1
            x, y = wall.sub(b'"wall_s": 0', x), wall.sub(b'"wall_s": 0', y)
        assert x == y, f"{name} differs between {a} and {b}"
