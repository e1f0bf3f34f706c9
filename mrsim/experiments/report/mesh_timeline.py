"""A decentralised run's mesh read back for the animation: who can talk to whom at a time, the
connected components (and the robot that optimises each), the messages with their sender,
receiver and path, and the bytes each node has relayed for others so far.

Reads the files ``mrsim.decentral.run`` writes (``mesh_contacts.csv``, ``components.csv``,
``mesh_messages.csv``; static radios from ``scenario.json``). A contact ``a,b,t_start_s,t_end_s``
holds from its start up to, not including, its end (the mesh re-evaluates the range every
``mesh.update_s``; the state between two evaluations is the earlier one's); contacts still
open when the run ended are closed at the simulation's end, after the last robot's last frame.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrsim.experiments.report.data import _csv


@dataclass(frozen=True, eq=False)
class MeshTimeline:
    radios: dict[str, np.ndarray]  # static radio -> xyz (world frame)
    contacts: Any = field(repr=False)  # DataFrame a, b, t_start_s, t_end_s
    components: tuple[tuple[float, tuple[tuple[str, ...], ...], tuple[str, ...]], ...] = \
        field(repr=False)  # (t_s, components' members, their optimisers), in time order
    messages: Any = field(repr=False)  # DataFrame of mesh_messages.csv, path split into tuples

    def edges_at(self, t_s: float) -> list[tuple[str, str]]:
        """Pairs of nodes in radio range at ``t_s`` (each pair once, as in mesh_contacts.csv)."""
        c = self.contacts
        live = (c["t_start_s"] <= t_s) & (t_s < c["t_end_s"])
        return [(str(a), str(b)) for a, b in zip(c["a"][live], c["b"][live])]

    def components_at(self, t_s: float) -> dict[str, tuple[tuple[str, ...], str]]:
        """node -> (its component's members, the robot that optimises it; '' for a component
        of radios only) at ``t_s``."""
        times = [t for t, _, _ in self.components]
        i = max(0, int(np.searchsorted(times, t_s, side="right")) - 1)
        _, comps, optimisers = self.components[i]
        return {node: (comp, opt) for comp, opt in zip(comps, optimisers) for node in comp}

    def relayed_bytes_until(self, t_s: float) -> dict[str, int]:
        """node -> bytes of others' messages routed through it (hops as a relay) up to ``t_s``,
        counted when the message was routed (as ``relayed.csv`` bins them)."""
        out: dict[str, int] = {}
        m = self.messages
        sel = m["t_sent_s"].to_numpy(dtype=float) <= t_s
        for path, size in zip(m["path"][sel], m["size_bytes"][sel]):
            for relay in path[1:-1]:
                out[relay] = out.get(relay, 0) + int(size)
        return out


def load_mesh(run_dir: str | Path) -> MeshTimeline | None:
    """The mesh of a decentralised run folder; None for a centralised run (no mesh files)."""
    run_dir = Path(run_dir)
    contacts = _csv(run_dir / "mesh_contacts.csv")
    comps = _csv(run_dir / "components.csv")
    messages = _csv(run_dir / "mesh_messages.csv")
    if comps is None or not (run_dir / "mesh_contacts.csv").is_file():
        return None
    import pandas as pd

    if contacts is None:  # header only: nobody ever in range
        contacts = pd.DataFrame({"a": [], "b": [], "t_start_s": [], "t_end_s": []})
    if messages is None:
        messages = pd.DataFrame({"src": [], "dst": [], "kind": [], "size_bytes": [],
                                 "t_sent_s": [], "t_delivered_s": [], "path": []})
    messages = messages.copy()
    messages["path"] = [tuple(str(p).split()) for p in messages["path"]]
    log = []
    for t, g in comps.groupby("t_s", sort=True):
        log.append((float(t), tuple(tuple(str(m).split()) for m in g["members"]),
                    tuple("" if pd.isna(o) else str(o) for o in g["optimiser"])))
    radios = {}
    sc = run_dir / "scenario.json"
    if sc.is_file():
        mesh = json.loads(sc.read_text()).get("mesh") or {}
        radios = {r["name"]: np.asarray(r["xyz"], dtype=float) for r in mesh.get("radios", [])}
    return MeshTimeline(radios, contacts, tuple(log), messages)
