"""The mesh's radio: per-pair links by default, one shared channel with ``network.medium: shared``
(two robots sending at once each get about half of it)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mrsim.config.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
MESH = ROOT / "scenarios" / "tiny_mesh.yaml"


def _standing(name: str, x_m: float, end_s: float = 100.0):
    """A robot that stands still at (x, 0, 0) for ``end_s`` seconds (what Mesh reads of it)."""
    T = np.tile(np.eye(4), (2, 1, 1))
    T[:, 0, 3] = x_m
    return SimpleNamespace(name=name, frame_index=np.arange(2), T_world_body_gt=T,
                           t_sim_s=lambda pos: np.asarray(pos, dtype=float) * end_s)


def _goodput_bps(medium: str, window_s: float = 3.0, size_bytes: int = 2500,
                 every_s: float = 0.01):
    """r1 and r3 (in range of each other and of r2) each send r2 a message every ``every_s``
    (2 Mbit/s offered each, on a 1 Mbit/s radio); returns each sender's payload bits delivered
    within the first ``window_s`` per second."""
    import simpy

    from mrsim.decentral.mesh import Mesh
    from mrsim.recorder import Recorder

    sc = load_scenario(MESH, {"network.medium": medium, "mesh.link": "1Mbps",
                              "mesh.range_m": 5.0})
    states = [_standing("r1", 0.0), _standing("r2", 1.0), _standing("r3", 2.0)]
    env = simpy.Environment()
    mesh = Mesh(env, sc, states, np.random.default_rng(0), Recorder())
    delivered = {0: 0, 2: 0}

    def arrived(src: int) -> None:
        if env.now <= window_s:
            delivered[src] += size_bytes * 8

    def sender(src: int):
        for i in range(int(window_s / every_s)):
            mesh.send(src, 1, "global", i, bytes(size_bytes), src, arrived)
            yield env.timeout(every_s)

    for src in delivered:
        env.process(sender(src))
    env.run(until=window_s + 1e-9)
    return {s: bits / window_s for s, bits in delivered.items()}


def test_shared_medium_splits_one_channel_between_simultaneous_senders():
    own = _goodput_bps("per-robot")
    shared = _goodput_bps("shared")
    for src in (0, 2):
        # per-pair links: each sender has its own 1 Mbit/s (less the packet headers)
        assert 0.9e6 < own[src] <= 1e6
        # one channel for the team: each gets about half of it
        assert shared[src] == pytest.approx(own[src] / 2, rel=0.1)
    assert shared[0] + shared[2] == pytest.approx(own[0], rel=0.05)


# -- bad input: robots that never meet, relays that do not exist ------------------------------

def test_isolated_robots_are_the_ones_no_path_ever_joins():
    from mrsim.decentral.world import isolated_robots

    states = [_standing("r1", 0.0, 10.0), _standing("r2", 1.0, 10.0), _standing("r3", 9.0, 10.0)]
    sc = load_scenario(MESH, {"mesh.range_m": 5.0})
    assert isolated_robots(sc, states) == ["r3"]
    bridge = {"mesh.radios": [{"name": "mid", "xyz": [5.0, 0.0, 0.0]}]}
    assert isolated_robots(load_scenario(MESH, {"mesh.range_m": 5.0, **bridge}), states) == []
    no_relay = {"mesh.range_m": 5.0, **bridge, "mesh.relays": ["r1", "r2"]}
    assert isolated_robots(load_scenario(MESH, no_relay), states) == ["r3"]


def test_a_relay_that_does_not_exist_is_one_line_from_the_cli(tmp_path, capsys):
    from mrsim.cli import main

    rc = main(["run", str(MESH), "--out", str(tmp_path / "x"), "--quiet",
               "--set", "mesh.relays=[r1, hub]"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1, err
    assert "mesh.relays[1]: 'hub' is not a robot or radio of the scenario" in err[0]
    assert not (tmp_path / "x").exists()
