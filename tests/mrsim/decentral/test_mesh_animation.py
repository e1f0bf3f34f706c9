"""The animation's mesh data against the truth: a two-robot team with a 0.6 m radio and a relay
radio where the robots part (MH_01 and MH_02 start together and drift apart after ~16 s): who
can talk to whom follows the true distances (ground-truth files), components too, messages
travel only over links that were up, and the relayed bytes are the relay's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
MESH = ROOT / "scenarios" / "tiny_mesh.yaml"
RANGE_M = 0.6
HUB_XYZ = (3.507, 1.337, 1.123)  # midway between the two robots at t = 18 s
UPDATE_S = 0.2


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from mrsim.cli import main

    out = tmp_path_factory.mktemp("mesh_anim") / "run"
    radios = json.dumps([{"name": "hub", "xyz": list(HUB_XYZ)}])
    assert main(["run", str(MESH), "--out", str(out), "--quiet", "--workers", "1",
                 "--set", f"mesh.range_m={RANGE_M}", "--set", f"mesh.radios={radios}"]) == 0
    return out


def _true_xyz(run_dir: Path):
    """node -> function of simulation time giving its true position (from *_gt.tum)."""
    out = {}
    for name in ("r1", "r2"):
        gt = np.loadtxt(run_dir / "trajectories" / f"{name}_gt.tum")
        t = gt[:, 0] - gt[0, 0]
        out[name] = lambda s, t=t, gt=gt: np.array([np.interp(s, t, gt[:, k]) for k in (1, 2, 3)])
    out["hub"] = lambda s: np.array(HUB_XYZ)
    return out


def _update_times(end_s: float):
    # the mesh re-evaluates every 0.2 s; sample halfway to the next evaluation
    k = np.arange(int(end_s / UPDATE_S))
    return k * UPDATE_S, k * UPDATE_S + UPDATE_S / 2


def test_edges_are_the_pairs_in_range(run):
    from mrsim.experiments.report.mesh_timeline import load_mesh

    mesh = load_mesh(run)
    xyz = _true_xyz(run)
    seen = {True: 0, False: 0}
    for t_eval, t in zip(*_update_times(20.0)):
        edges = {frozenset(e) for e in mesh.edges_at(t)}
        for a, b in (("r1", "r2"), ("r1", "hub"), ("r2", "hub")):
            d = float(np.linalg.norm(xyz[a](t_eval) - xyz[b](t_eval)))
            if abs(d - RANGE_M) < 0.05:
                continue  # too close to the boundary to call from the files' precision
            assert (frozenset((a, b)) in edges) == (d < RANGE_M), (a, b, t, d)
            seen[d < RANGE_M] += 1
    assert seen[True] > 50 and seen[False] > 50  # both cases happen in this run
    assert {frozenset(e) for e in mesh.edges_at(1.0)} == {frozenset(("r1", "r2"))}


def test_components_and_optimisers_follow_the_edges(run):
    from mrsim.decentral.mesh import components
    from mrsim.experiments.report.mesh_timeline import load_mesh

    mesh = load_mesh(run)
    nodes = ["r1", "r2", "hub"]
    changes = set()
    for t in _update_times(20.0)[1]:
        adj = np.zeros((3, 3), bool)
        for a, b in mesh.edges_at(t):
            adj[nodes.index(a), nodes.index(b)] = adj[nodes.index(b), nodes.index(a)] = True
        want = {nodes[v]: tuple(nodes[u] for u in c) for c in components(adj) for v in c}
        got = mesh.components_at(t)
        assert {n: got[n][0] for n in nodes} == want, t
        for n in ("r1", "r2"):  # the lowest robot id of the component optimises
            assert got[n][1] == min(r for r in want[n] if r != "hub")
        changes.add(tuple(sorted(want.values())))
    assert len(changes) >= 3  # together, apart (each with the hub or alone), merged again


def test_messages_travel_over_links_that_were_up_and_relays_are_counted(run):
    import pandas as pd

    from mrsim.experiments.report.mesh_timeline import load_mesh

    mesh = load_mesh(run)
    m = mesh.messages
    assert len(m) > 100 and set(m["src"]) == {"r1", "r2"}
    for path, t in zip(m["path"], m["t_sent_s"]):
        edges = {frozenset(e) for e in mesh.edges_at(float(t))}
        assert all(frozenset(h) in edges for h in zip(path, path[1:])), (path, t)
    relayed = mesh.relayed_bytes_until(1e9)
    assert set(relayed) == {"hub"} and relayed["hub"] > 0  # the robots never relay here
    assert relayed["hub"] == pd.read_csv(run / "relayed.csv")["bytes"].sum()
    through_hub = m[[len(p) == 3 for p in m["path"]]]
    assert len(through_hub) and (through_hub["t_sent_s"] > 16.0).all()
    assert mesh.relayed_bytes_until(16.0) == {}


def test_the_animation_draws_a_mesh_run(run, tmp_path):
    from PIL import Image

    from mrsim.experiments.report.animation import write_animation
    from mrsim.experiments.report.data import load_run
    from mrsim.experiments.report.mesh_layer import along_path

    gif = write_animation(load_run(run), tmp_path / "run.gif", max_frames=6)
    assert Image.open(gif).n_frames == 6
    pts = [np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([1.0, 2.0])]
    assert np.allclose(along_path(pts, 0.25), [0.5, 0.0])
    assert np.allclose(along_path(pts, 0.75), [1.0, 1.0])
    assert np.allclose(along_path(pts, 1.0), [1.0, 2.0])
    assert np.allclose(along_path(pts[:1], 0.5), [0.0, 0.0])
