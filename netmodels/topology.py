"""A network of links: robots and a server joined by links, messages routed hop by hop.

The graph (networkx) has robots and the server as nodes and links as edges. Each direction of an
edge is its own ``Link`` (spec from the edge's ``link`` attribute, or ``uplink``/``downlink``
... see ``Topology``). A message goes along a shortest path (fewest hops); every relay stores the
whole message and forwards it on its own outgoing link, sharing that link's queue with its own
traffic, as mesh radios relaying for each other underground do. A robot that cannot reach the
server (or be reached from it) is an error when the topology is built, not a silent loss.
"""

from __future__ import annotations

from collections.abc import Iterable
from itertools import pairwise
from typing import Any

import numpy as np

from netmodels.errors import NetmodelsError
from netmodels.grammar import parse_link
from netmodels.linkspec import LinkSpec
from netmodels.simlink import Delivery, Link


class Route:
    """The path between two nodes, used like a ``Link`` (``send``, ``send_message``,
    ``queue_bytes`` of its first hop)."""

    def __init__(self, topology: Topology, nodes: list):
        self.topology = topology
        self.nodes = nodes
        self.hops = [topology.link(a, b) for a, b in pairwise(nodes)]
        self.name = "->".join(str(n) for n in nodes)

    def send(self, message_id: Any, size_bytes: int, payload: Any = None):
        return self.send_message(message_id, size_bytes, payload)[0]

    def send_message(self, message_id: Any, size_bytes: int, payload: Any = None):
        """Events for the end-to-end ``Delivery`` and for leaving the first hop's queue."""
        env = self.topology.env
        t_sent = env.now
        done = env.event()
        first, left = self.hops[0].send_message(message_id, size_bytes, payload)
        totals = {"wire": 0, "retx": 0, "t_left": t_sent}

        def hop_done(ev, i: int) -> None:
            d: Delivery = ev.value
            if i == 0:
                totals["t_left"] = d.t_left_queue_s
            totals["wire"] += d.wire_bytes
            totals["retx"] += d.retransmitted_bytes
            if d.delivered and i + 1 < len(self.hops):
                nxt = self.hops[i + 1].send(message_id, size_bytes, payload)
                nxt.callbacks.append(lambda e: hop_done(e, i + 1))
                return
            reason = d.reason if d.delivered else f"{d.reason} on {self.hops[i].name}"
            done.succeed(Delivery(message_id, d.delivered, t_sent, d.t_delivered_s, d.t_event_s,
                                  totals["t_left"], size_bytes, totals["wire"], totals["retx"],
                                  reason, payload))

        first.callbacks.append(lambda e: hop_done(e, 0))
        return done, left

    @property
    def queue_bytes(self) -> int:
        return self.hops[0].queue_bytes

    def time_to_drain_s(self) -> float:
        return self.hops[0].time_to_drain_s()


class Topology:
    """Links between robots and a server, from a networkx graph.

    Edge attributes: ``link`` (a spec string or ``LinkSpec``) for both directions, or
    ``link_fwd``/``link_rev`` for the direction from the edge's first/second node as networkx
    lists them (directed graphs: ``link`` is the edge's own direction). Edges without a spec use
    ``default_spec``. Each directed link draws its own stream from ``rng`` (in sorted order).
    """

    def __init__(self, env, graph, rng: np.random.Generator, *, server: str = "server",
                 default_spec: LinkSpec | str | None = None):
        import networkx as nx

        self.env = env
        self.server = server
        if server not in graph:
            raise NetmodelsError(f"topology: the server node {server!r} is not in the graph "
                                 f"(nodes: {', '.join(sorted(map(str, graph.nodes)))})")
        self.graph = graph.to_directed() if not graph.is_directed() else graph.copy()
        specs: dict[tuple, LinkSpec] = {}
        for u, v, attrs in graph.edges(data=True):
            for a, b, key in ((u, v, "link_fwd"), (v, u, "link_rev")):
                if graph.is_directed() and (a, b) != (u, v):
                    continue
                text = attrs.get(key, attrs.get("link", default_spec))
                if text is None:
                    raise NetmodelsError(f"topology: edge {a!r}-{b!r} has no 'link' attribute "
                                         f"and no default_spec was given")
                specs[(a, b)] = parse_link(text) if isinstance(text, str) else text
        self.graph = nx.DiGraph(list(specs))
        self.graph.add_nodes_from(graph.nodes)
        edges = sorted(specs, key=lambda e: (str(e[0]), str(e[1])))
        rngs = rng.spawn(len(edges))
        self._links = {e: Link(env, specs[e], r, f"{e[0]}->{e[1]}") for e, r in zip(edges, rngs)}
        self._routes: dict[tuple, Route] = {}
        for node in sorted(self.graph.nodes, key=str):
            if node == server:
                continue
            for a, b, what in ((node, server, "reach"), (server, node, "be reached from")):
                if not nx.has_path(self.graph, a, b):
                    raise NetmodelsError(f"topology: robot {node!r} cannot {what} the server "
                                         f"{server!r}: no path of links; connect it or remove it")

    @classmethod
    def star(cls, env, robots: Iterable[str], spec: LinkSpec | str, rng: np.random.Generator, *,
             downlink: LinkSpec | str | None = None, server: str = "server") -> Topology:
        """The default: every robot straight to the server (``downlink`` defaults to ``spec``)."""
        import networkx as nx

        g = nx.DiGraph()
        g.add_node(server)
        for r in robots:
            g.add_edge(r, server, link=spec)
            g.add_edge(server, r, link=downlink if downlink is not None else spec)
        return cls(env, g, rng, server=server)

    def link(self, a, b) -> Link:
        """The ``Link`` carrying traffic from ``a`` to neighbour ``b``."""
        try:
            return self._links[(a, b)]
        except KeyError:
            raise NetmodelsError(f"topology: no link from {a!r} to {b!r}") from None

    def route(self, src, dst) -> Route:
        """The shortest path from ``src`` to ``dst`` (fewest hops; ties: the first found by a
        breadth-first search in node-name order)."""
        key = (src, dst)
        if key not in self._routes:
            import networkx as nx

            if src not in self.graph or dst not in self.graph:
                raise NetmodelsError(f"topology: unknown node {src if src not in self.graph else dst!r}")
            try:
                paths = sorted(nx.all_shortest_paths(self.graph, src, dst),
                               key=lambda p: [str(n) for n in p])
            except nx.NetworkXNoPath:
                raise NetmodelsError(f"topology: no path from {src!r} to {dst!r}") from None
            self._routes[key] = Route(self, paths[0])
        return self._routes[key]

    def uplink(self, robot) -> Route:
        return self.route(robot, self.server)

    def downlink(self, robot) -> Route:
        return self.route(self.server, robot)

    def send(self, src, dst, message_id: Any, size_bytes: int, payload: Any = None):
        return self.route(src, dst).send(message_id, size_bytes, payload)

    @property
    def links(self) -> dict[tuple, Link]:
        return dict(self._links)
