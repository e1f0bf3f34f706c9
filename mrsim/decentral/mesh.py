"""The team's radio mesh over time: true positions, who can talk to whom, routes, links.

Nodes are the robots (ids 0 .. R-1, the scenario's order) and the static radios after them.
Two nodes can talk while their true distance is at most ``mesh.range_m`` (or the pathloss
profile's range): re-evaluated every ``mesh.update_s``. Each ordered pair of nodes has its own
netmodels ``Link`` of ``mesh.link`` (a ``pathloss=`` spec gets the true distance at each send),
or, with ``network.medium: shared``, every pair uses one ``SharedMedium`` (one radio channel
for the whole team). A message goes along the shortest path (fewest hops; ties: lower node ids)
over the current graph whose intermediate nodes are relays, hop by hop through netmodels'
``Route`` (each relay stores the whole message and forwards it on its own link). A robot
replays its sequence between its start offset and its last frame; before and after, it stands
at its first / last true position (its radio stays on).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from mrsim.recorder import MessageRecord


@dataclass(frozen=True)
class Contact:
    a: str
    b: str
    t_start_s: float
    t_end_s: float


class Positions:
    """True positions (world frame) of every node at a simulation time."""

    def __init__(self, states, radios):
        self._t = [s.t_sim_s(np.arange(len(s.frame_index))) for s in states]
        self._xyz = [s.T_world_body_gt[:, :3, 3] for s in states]
        self._static = np.array([r.xyz for r in radios], dtype=np.float64).reshape(-1, 3)

    def at(self, t_s: float) -> np.ndarray:
        rows = [[np.interp(t_s, t, xyz[:, k]) for k in range(3)]
                for t, xyz in zip(self._t, self._xyz)]
        return np.vstack([np.array(rows).reshape(-1, 3), self._static])

    def distances(self, t_s: float) -> np.ndarray:
        p = self.at(t_s)
        return np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)

    def distance(self, a: int, b: int, t_s: float) -> float:
        p = self.at(t_s)
        return float(np.linalg.norm(p[a] - p[b]))


def within_range(dist: np.ndarray, range_m: float) -> np.ndarray:
    adj = dist <= range_m
    np.fill_diagonal(adj, False)
    return adj


def components(adj: np.ndarray) -> list[tuple[int, ...]]:
    """Connected components of a symmetric adjacency matrix, each sorted, by lowest node."""
    seen = np.zeros(len(adj), bool)
    out = []
    for s in range(len(adj)):
        if seen[s]:
            continue
        comp, todo = [], deque([s])
        seen[s] = True
        while todo:
            u = todo.popleft()
            comp.append(u)
            for v in np.flatnonzero(adj[u] & ~seen):
                seen[v] = True
                todo.append(int(v))
        out.append(tuple(sorted(comp)))
    return out


def shortest_path(adj: np.ndarray, src: int, dst: int, relays: np.ndarray) -> list[int] | None:
    """Fewest hops from ``src`` to ``dst``; intermediate nodes must be relays; ties: the
    breadth-first search in node order. None when there is no such path."""
    if src == dst:
        return [src]
    parent = {src: src}
    todo = deque([src])
    while todo:
        u = todo.popleft()
        if u != src and not relays[u]:
            continue  # may receive, may not forward
        for v in np.flatnonzero(adj[u]):
            v = int(v)
            if v in parent:
                continue
            parent[v] = u
            if v == dst:
                path = [v]
                while path[-1] != src:
                    path.append(parent[path[-1]])
                return path[::-1]
            todo.append(v)
    return None


class Mesh:
    """Connectivity over time plus the links; ``send`` routes a message over the mesh."""

    def __init__(self, env, sc, states, rng: np.random.Generator, recorder):
        from netmodels import Link, SharedMedium, parse_link

        self.env = env
        self.rec = recorder
        self.names = [s.name for s in states] + [r.name for r in sc.mesh.radios]
        self.n_robots = len(states)
        self.range_m = sc.mesh.effective_range_m()
        self.update_s = sc.mesh.update_s
        relays = sc.mesh.relays
        self.relays = np.array([relays is None or n in relays for n in self.names])
        self.positions = Positions(states, sc.mesh.radios)
        spec = parse_link(sc.mesh.link)
        n = len(self.names)
        pairs = [(a, b) for a in range(n) for b in range(n) if a != b]
        medium = (SharedMedium(env, spec, rng, scheduling=sc.network.scheduling, name="mesh")
                  if sc.network.medium == "shared" else None)
        rngs = rng.spawn(len(pairs))
        self._links = {}
        for (a, b), r in zip(pairs, rngs):
            fn = None
            if spec.pathloss is not None:
                def fn(t, a=a, b=b):
                    return self.positions.distance(a, b, t)
            name = f"{self.names[a]}->{self.names[b]}"
            self._links[(self.names[a], self.names[b])] = (
                medium.link(name, distance_fn=fn) if medium is not None
                else Link(env, spec, r, name, distance_fn=fn))
        self.adj = within_range(self.positions.distances(0.0), self.range_m)
        self.comps = components(self.adj)
        self._open: dict[tuple[int, int], float] = {}
        self.contacts: list[Contact] = []
        self.component_log: list[tuple[float, tuple[tuple[int, ...], ...]]] = []
        self.relay_log: list[tuple[float, str, int]] = []  # (t, relay, bytes) at routing
        self.routes: list[tuple[MessageRecord, int, tuple[int, ...]]] = []  # (record, dst, path)
        self.no_route = 0
        self._listeners: list = []
        self._note(0.0)

    # -- connectivity --------------------------------------------------------------------------
    def on_change(self, fn) -> None:
        """``fn()`` after every change of the components."""
        self._listeners.append(fn)

    def process(self):
        while True:
            yield self.env.timeout(self.update_s)
            adj = within_range(self.positions.distances(self.env.now), self.range_m)
            if (adj != self.adj).any():
                self.adj = adj
                old = self.comps
                self.comps = components(adj)
                self._note(self.env.now)
                if self.comps != old:
                    for fn in self._listeners:
                        fn()

    def _note(self, t: float) -> None:
        pairs = {(int(a), int(b)) for a, b in zip(*np.nonzero(np.triu(self.adj)))}
        for p in sorted(set(self._open) - pairs):
            self.contacts.append(Contact(self.names[p[0]], self.names[p[1]],
                                         self._open.pop(p), t))
        for p in sorted(pairs - set(self._open)):
            self._open[p] = t
        if not self.component_log or self.component_log[-1][1] != tuple(self.comps):
            self.component_log.append((t, tuple(self.comps)))

    def close(self, t_end: float) -> None:
        """Close the contacts still open at the end of the run."""
        for p in sorted(self._open):
            self.contacts.append(Contact(self.names[p[0]], self.names[p[1]], self._open[p],
                                         t_end))
        self._open.clear()

    def component_of(self, node: int) -> tuple[int, ...]:
        return next(c for c in self.comps if node in c)

    def neighbours(self, node: int) -> list[int]:
        return [int(v) for v in np.flatnonzero(self.adj[node])]

    def optimiser_of(self, robot: int) -> int:
        """The lowest robot id of the robot's component (radios do not optimise)."""
        return min(v for v in self.component_of(robot) if v < self.n_robots)

    # -- links and routes ----------------------------------------------------------------------
    def link(self, a: str, b: str):
        """The netmodels ``Link`` from node ``a`` to node ``b`` (netmodels ``Route`` asks)."""
        return self._links[(a, b)]

    def links_from(self, node: int):
        return [lk for (a, _), lk in self._links.items() if a == self.names[node]]

    def queue_bytes(self, a: int, b: int) -> int:
        return self._links[(self.names[a], self.names[b])].queue_bytes

    def send(self, src: int, dst: int, kind: str, msg_id: int, data: bytes, payload,
             on_delivered, on_lost=None) -> MessageRecord:
        """Route ``data`` from ``src`` to ``dst`` now; ``on_delivered(payload)`` at arrival.
        No path now: the message is recorded with outcome ``no-route`` and not sent."""
        from netmodels.topology import Route

        rec = MessageRecord(self.names[src], kind, msg_id, len(data), None,
                            t_made_s=self.env.now)
        self.rec.messages.append(rec)
        path = shortest_path(self.adj, src, dst, self.relays)
        if path is None:
            rec.outcome = "no-route"
            self.no_route += 1
            if on_lost is not None:
                on_lost(payload)
            return rec
        rec.t_sent_s = self.env.now
        rec.outcome = "in-flight"
        self.routes.append((rec, dst, tuple(path)))
        for relay in path[1:-1]:
            self.relay_log.append((self.env.now, self.names[relay], len(data)))
        route = Route(self, [self.names[v] for v in path])
        done, _ = route.send_message(msg_id, len(data), payload)

        def finished(ev) -> None:
            d = ev.value
            rec.t_resolved_s = d.t_event_s
            if d.delivered:
                rec.t_delivered_s = d.t_delivered_s
                rec.outcome = "delivered"
                on_delivered(payload)
            else:
                rec.outcome = "lost"
                if on_lost is not None:
                    on_lost(payload)

        done.callbacks.append(finished)
        return rec

    # -- accounting ----------------------------------------------------------------------------
    def bytes_transmitted(self, node: int) -> int:
        """Payload bytes the node handed to its links (its own and what it relayed)."""
        return int(sum(lk.stats.bytes_offered for lk in self.links_from(node)))
