"""What the animation draws of a decentralised run's mesh (``mrsim.experiments.report.animation``
calls it when the run folder has the mesh files):

- a grey line between two nodes while they are in radio range (who can talk to whom);
- a ring around each robot in the colour of the robot that optimises its connected component
  (robots in one component share a ring colour; components merge and split as robots move);
- static relay radios as black triangles;
- messages travelling along the path the mesh routed them (hop by hop through relays), from
  sender to receiver, in the sender's colour, between where the nodes stood when it was sent
  (a message is shown for at least a frame and a half, so that it stays visible: the nodes may
  have moved on, or out of range, meanwhile);
- a side table: per node, its component's optimiser and the bytes it has relayed for others.
"""

from __future__ import annotations

import numpy as np

from mrsim.experiments.report.mesh_timeline import MeshTimeline

RING_SIZE = 190  # points^2: the ring around a robot (its head is 8 pt)
EDGE_STYLE = {"color": "0.25", "linewidth": 2.4, "linestyle": (0, (2, 1.5))}


def node_positions(paths, radios, position_at, t_s) -> dict[str, np.ndarray]:
    """Every node's xy at ``t_s`` (a time: (2,) each; an array of n times: (n, 2) each):
    robots along their path, radios where they stand."""
    n = np.size(t_s)
    xy = {robot: position_at(p, t_s) for robot, p in paths.items()}
    xy.update({name: np.tile(np.asarray(p[:2], dtype=float), (n, 1))
               for name, p in radios.items()})
    return {k: v[0] for k, v in xy.items()} if np.ndim(t_s) == 0 else xy


def along_path(points: list[np.ndarray], frac: float) -> np.ndarray:
    """The point ``frac`` (0..1) of the way along a polyline, each hop an equal share."""
    hops = len(points) - 1
    if hops <= 0:
        return points[0]
    x = min(max(frac, 0.0), 1.0) * hops
    i = min(int(x), hops - 1)
    return points[i] + (x - i) * (points[i + 1] - points[i])


class MeshLayer:
    """The mesh's animated artists on ``ax``; ``draw(t_s, xy)`` updates them for one frame."""

    def __init__(self, ax, mesh: MeshTimeline, robots, colour, min_flight_s: float,
                 kind_markers: dict, lost_shown_s: float, positions):
        """``positions(t_array)``: node -> (n, 2) positions at those times."""
        from matplotlib.collections import LineCollection

        self.mesh = mesh
        self.robots = list(robots)
        self.colour = colour
        self.edges = LineCollection([], zorder=3, **EDGE_STYLE)
        ax.add_collection(self.edges)
        ax.plot([], [], label="in radio range", **EDGE_STYLE)
        self.rings = ax.scatter([], [], s=RING_SIZE, facecolors="none", linewidths=2.2,
                                zorder=4)
        ax.scatter([], [], s=RING_SIZE * 0.6, facecolors="none", edgecolors="0.35",
                   linewidths=2.0, label="ring: its component's optimiser")
        for name, xyz in mesh.radios.items():
            ax.plot(xyz[0], xyz[1], marker="^", markersize=10, color="black", linestyle="none")
            ax.annotate(name, xyz[:2], xytext=(0, 8), textcoords="offset points",
                        ha="center", fontsize=8)
        if mesh.radios:
            ax.plot([], [], marker="^", color="black", linestyle="none", label="relay radio")
        m = mesh.messages
        known = set(self.robots) | set(mesh.radios)
        m = m[np.array([all(n in known for n in p) for p in m["path"]], dtype=bool)]
        self.t0 = m["t_sent_s"].to_numpy(dtype=float)
        t1 = m["t_delivered_s"].to_numpy(dtype=float)
        self.delivered = np.isfinite(t1)
        self.t1 = np.where(self.delivered, np.maximum(t1, self.t0 + min_flight_s),
                           self.t0 + lost_shown_s)
        at_send = positions(self.t0)
        self.points = [np.array([at_send[n][i] for n in path])
                       for i, path in enumerate(m["path"])]
        self.sender = m["src"].astype(str).to_numpy()
        self.kind = m["kind"].astype(str).to_numpy()
        self.dots = {}
        for kind in [k for k in kind_markers if k in set(self.kind)]:
            marker, size_pt, label = kind_markers[kind]
            self.dots[kind] = ax.scatter([], [], s=size_pt, marker=marker, zorder=6)
            ax.scatter([], [], s=size_pt, marker=marker, color="0.35", label=label)
        self.lost = ax.scatter([], [], s=40, marker="x", color="#d62728", zorder=7,
                               label="lost message")
        self.table = ax.text(1.05, 1.0, "", transform=ax.transAxes, va="top", ha="left",
                             family="monospace", fontsize=7.5, clip_on=False)

    @property
    def artists(self) -> list:
        return [self.edges, self.rings, *self.dots.values(), self.lost, self.table]

    def draw(self, t_s: float, xy: dict[str, np.ndarray]) -> None:
        empty = np.zeros((0, 2))
        self.edges.set_segments([[xy[a], xy[b]] for a, b in self.mesh.edges_at(t_s)
                                 if a in xy and b in xy])
        comps = self.mesh.components_at(t_s)
        self.rings.set_offsets(np.array([xy[r] for r in self.robots]).reshape(-1, 2))
        self.rings.set_edgecolors([self.colour.get(comps.get(r, ((), ""))[1], "0.6")
                                   for r in self.robots])
        live = np.flatnonzero((self.t0 <= t_s) & (t_s < self.t1))
        pos = np.zeros((len(live), 2))
        for j, i in enumerate(live):
            frac = (t_s - self.t0[i]) / max(self.t1[i] - self.t0[i], 1e-9)
            pos[j] = along_path(self.points[i], frac if self.delivered[i] else 0)
        flying = self.delivered[live]
        for kind, art in self.dots.items():
            sel = flying & (self.kind[live] == kind)
            art.set_offsets(pos[sel] if sel.any() else empty)
            art.set_color([self.colour.get(s, "0.4") for s in self.sender[live][sel]])
        self.lost.set_offsets(pos[~flying] if (~flying).any() else empty)
        relayed = self.mesh.relayed_bytes_until(t_s)
        rows = ["node     optimiser  relayed"]
        for node in self.robots + list(self.mesh.radios):
            opt = comps.get(node, ((), ""))[1] or "-"
            rows.append(f"{node[:8]:<8} {opt[:9]:<9} {relayed.get(node, 0) / 1000:6.1f} kB")
        n = len({c for c, _ in comps.values()})
        rows.append(f"{n} component{'s' * (n != 1)}")
        self.table.set_text("\n".join(rows))
