"""One robot of a decentralised team: a SimPy process over its inbox.

The robot (``mrsim.robot.process``) hands each keyframe to :class:`Agent` as it would to an
exchange strategy. The agent keeps the full keyframe (to answer requests), makes its global
signature (``mrsim.robot.exchange.top_words``, as the two-stage exchange) and admits it to its
own :class:`~mrsim.decentral.peer.PeerServer`. Every ``mesh.gossip_s`` it sends a hello (its
summary vector) to the robots of its component; a hello heard starts the exchange of what the
peer lacks (:mod:`mrsim.decentral.gossip`). Candidate loops are verified with the owner of the
other keyframe (a request routed to it, its full keyframe routed back); verified loops are
spread like globals. The lowest robot of each component optimises its pose graph and sends
each member a result: every robot of the member's map in the member's own frame
(:mod:`mrsim.decentral.election`).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from mrsim.messages import CodecError, GlobalMessage, KeyframeMessage, RequestMessage
from mrsim.decentral.gossip import Holdings, to_send
from mrsim.decentral.wire import HelloMessage, LoopMessage, ResultMessage, decode_any

OPTIMISE = "optimise"  # inbox sentinel: look whether to optimise now
HELLO = "hello"  # inbox sentinel: beacon now


@dataclass
class BeliefSample:
    """What one robot knows at one time (``knowledge.csv`` and the team ATE)."""

    t_s: float
    robot: int
    component: tuple[int, ...]
    optimiser: int
    globals_held: tuple[int, ...]
    loops_held: int
    team: dict  # robot -> T_self0_odom of that robot (the latest result), self included


@dataclass
class AgentStats:
    hellos: int = 0
    requests_answered: int = 0
    requests_unavailable: int = 0
    results_sent: int = 0
    results_applied: int = 0
    loops_verified: int = 0
    loops_received: int = 0
    loops_pending: int = 0
    optimisations: int = 0
    decode_errors: int = 0
    t_first_known: dict = field(default_factory=dict)  # (origin, kf) -> first time a peer held it


class Agent:
    primary_kind = "global"

    def __init__(self, env, me: int, sc, mesh, state, server, vocabulary, recorder,
                 knowledge: dict, first_known: dict):
        import simpy

        self.env = env
        self.me = me
        self.sc = sc
        self.mesh = mesh
        self.state = state
        self.server = server
        self.vocab = vocabulary
        self.rec = recorder
        self.n = mesh.n_robots
        self.inbox = simpy.Store(env)
        server.inbox = self.inbox  # the two-stage timers come back through it
        self.memory: OrderedDict[int, KeyframeMessage] = OrderedDict()
        self.globals = Holdings(self.n)
        self.loops = Holdings(self.n)
        self.heard: dict[int, tuple[tuple[int, ...], tuple[int, ...]]] = {}
        self._next: dict[tuple[str, int, int], int] = {}  # (kind, peer, origin) -> next to send
        self._pending_loops: list[LoopMessage] = []
        self.team: dict[int, np.ndarray] = {me: np.eye(4)}
        self.team_seq = -1
        self.dirty = False  # loops or members changed since the last optimisation
        self.knowledge = knowledge  # (verifier, seq) -> {robot: t}: who knows each loop, when
        self.first_known = first_known  # (origin, kf) -> first time another robot held it
        self.counts = AgentStats()
        self._n_loops_seen = 0
        self._compression = sc.exchange.compression
        mesh.on_change(self._members_changed)

    # -- the robot's side (called by mrsim.robot.process) ---------------------------------------
    def on_keyframe(self, msg: KeyframeMessage, kf_rec) -> None:
        from mrsim.robot.exchange import top_words

        ids, w = top_words(self.vocab.transform(msg.descriptors), self.sc.exchange.global_words)
        g = GlobalMessage(msg.robot_id, msg.keyframe_id, msg.t_ns, msg.T_odom_body, ids, w)
        self.memory[msg.keyframe_id] = msg
        while len(self.memory) > self.sc.exchange.keyframe_memory:
            self.memory.popitem(last=False)
        kf_rec.sent = True
        self.inbox.put(("wire", g.encode(self._compression), self.me))

    def on_request(self, keyframe_ids) -> None:  # pragma: no cover - no downlink here
        """Requests arrive over the mesh (:meth:`_answer`), never on a downlink."""

    def stats_dict(self) -> dict:
        s = self.counts
        return {"hellos_sent": s.hellos, "requests_answered": s.requests_answered,
                "requests_unavailable": s.requests_unavailable, "results_sent": s.results_sent,
                "results_applied": s.results_applied, "loops_verified": s.loops_verified,
                "loops_received": s.loops_received, "loops_never_placed":
                len(self._pending_loops), "optimisations": s.optimisations,
                "inbox_waiting_end": len(self.inbox.items)}

    def stats(self) -> dict:
        return self.stats_dict()

    # -- SimPy ---------------------------------------------------------------------------------
    def process(self):
        spec = self.sc.server
        ts = self.server.two_stage
        while True:
            item = yield self.inbox.get()
            added = False
            if ts.is_timer(item):
                added = self._collect(lambda: ts.expire(item))
            elif item == HELLO:
                self._hello()
            elif item != OPTIMISE:
                how, data, src = item
                msg = data if how == "local" else self._decode(data)
                if msg is None:
                    continue
                if spec.process_keyframe_s > 0 and self._costs_time(msg):
                    yield self.env.timeout(spec.process_keyframe_s)
                added = self._receive(msg, data, src)
            self.dirty = self.dirty or added
            if self.dirty and (added or item == OPTIMISE) and self.is_optimiser:
                if spec.process_optimise_s > 0:
                    yield self.env.timeout(spec.process_optimise_s)
                self._optimise()

    def ticker(self):
        """Hellos every ``mesh.gossip_s``; an optimisation check every ``optimise_period_s``."""
        mesh = self.sc.mesh
        t_hello = t_opt = 0.0
        while True:
            if t_hello <= t_opt:
                yield self.env.timeout(max(t_hello - self.env.now, 0.0))
                self.inbox.put(HELLO)
                t_hello += mesh.gossip_s
            else:
                yield self.env.timeout(max(t_opt - self.env.now, 0.0))
                self.inbox.put(OPTIMISE)
                t_opt += mesh.optimise_period_s

    @property
    def is_optimiser(self) -> bool:
        return self.mesh.optimiser_of(self.me) == self.me

    def _members_changed(self) -> None:
        self.dirty = True

    def belief(self) -> BeliefSample:
        comp = self.mesh.component_of(self.me)
        return BeliefSample(self.env.now, self.me, tuple(r for r in comp if r < self.n),
                            self.mesh.optimiser_of(self.me), self.globals.counts(),
                            sum(self.loops.counts()), dict(self.team))

    # -- sending -------------------------------------------------------------------------------
    def _send(self, dst: int, kind: str, msg_id: int, data: bytes, on_lost=None):
        def delivered(payload, dst=dst):
            self.mesh_deliver(dst, payload)

        return self.mesh.send(self.me, dst, kind, msg_id, data, (self.me, data), delivered,
                              on_lost)

    mesh_deliver = None  # set by the world: (dst, (src, data)) -> puts into dst's inbox

    def _members(self) -> list[int]:
        return [r for r in self.mesh.component_of(self.me) if r < self.n and r != self.me]

    def _hello(self) -> None:
        hello = HelloMessage(self.me, self.globals.counts(), self.loops.counts()).encode()
        for r in self._members():
            self.counts.hellos += 1
            self._send(r, "hello", self.counts.hellos, hello)

    def _gossip(self, peer: int) -> None:
        """Send ``peer`` what it lacks and this robot is to send (its hello just came)."""
        comp = tuple(r for r in self.mesh.component_of(self.me) if r < self.n)
        if peer not in comp:
            return
        budget = self.sc.mesh.gossip_batch
        for kind, hold, index in (("loop", self.loops, 1), ("global", self.globals, 0)):
            held = {r: v[index] for r, v in self.heard.items()}
            held[self.me] = hold.counts()
            for origin in range(self.n):
                if budget <= 0 or not to_send(self.me, peer, origin, held, comp):
                    continue
                key = (kind, peer, origin)
                start = max(held[peer][origin], self._next.get(key, 0))
                stop = min(len(hold.items[origin]), start + budget)
                for seq in range(start, stop):
                    if self.mesh.queue_bytes(self.me, self._first_hop(peer)) > \
                            self.sc.mesh.queue_limit_bytes:
                        return
                    label = kind if origin == self.me else "relay"  # others': forwarded
                    self._send(peer, label, seq, hold.items[origin][seq],
                               on_lost=lambda _p, key=key, seq=seq: self._lost(key, seq))
                    self._next[key] = seq + 1
                    budget -= 1

    def _first_hop(self, peer: int) -> int:
        from mrsim.decentral.mesh import shortest_path

        path = shortest_path(self.mesh.adj, self.me, peer, self.mesh.relays)
        return path[1] if path is not None and len(path) > 1 else peer

    def _lost(self, key, seq: int) -> None:
        self._next[key] = min(self._next.get(key, seq), seq)

    def send_request(self, robot: int, data: bytes, seq: int) -> None:
        """The PeerServer's two-stage request: to the owner over the mesh, or answered here."""
        if robot == self.me:
            self._answer(data, self.me)
        else:
            self._send(robot, "request", seq, data)

    def _answer(self, data: bytes, requester: int) -> None:
        from mrsim.messages import decode

        msg = decode(data)
        for k in msg.keyframe_ids:
            full = self.memory.get(int(k))
            if full is None:
                self.counts.requests_unavailable += 1
                continue
            if requester == self.me:
                self.inbox.put(("local", full, self.me))
            else:
                self.counts.requests_answered += 1
                self._send(requester, "keyframe", full.keyframe_id,
                           full.encode(self._compression))

    # -- receiving -----------------------------------------------------------------------------
    def _decode(self, data: bytes):
        """A message off the mesh, or None (counted and logged) when it does not decode."""
        try:
            return decode_any(data, {self.server.code: self.server.binary})
        except CodecError as exc:
            self.counts.decode_errors += 1
            self.rec.log.append(f"{self.env.now:.3f}s: {self.state.name} rejected a message: "
                                f"{exc}")
            return None

    def _costs_time(self, msg) -> bool:
        """Whether ``server.process_keyframe_s`` is spent on ``msg``: a keyframe this robot
        admits to its database (a global it does not hold yet, or a full keyframe), as the
        central server spends it per keyframe message. Hellos, loops, results, requests and
        duplicate globals cost no modelled time (before, every message did: with ten robots
        the hellos and duplicates alone kept a robot's inbox from ever draining)."""
        if isinstance(msg, KeyframeMessage):
            return True
        if isinstance(msg, GlobalMessage):
            return not self.globals.has(msg.robot_id, msg.keyframe_id)
        return False

    def _receive(self, msg, data, src: int) -> bool:
        """One decoded message; ``data``: its bytes as received (for a ``local`` item, this
        robot's own full keyframe answering its own request, the KeyframeMessage itself)."""
        if isinstance(msg, HelloMessage):
            self.heard[src] = (msg.globals_held, msg.loops_held)
            self._gossip(src)
            return False
        if isinstance(msg, GlobalMessage):
            return self._admit_globals(msg, data)
        if isinstance(msg, LoopMessage):
            return self._admit_loops(msg)
        if isinstance(msg, RequestMessage):
            self._answer(data, src)
            return False
        if isinstance(msg, KeyframeMessage):
            return self._collect(lambda: self.server.handle(msg))
        if isinstance(msg, ResultMessage):
            self.apply_result(msg)
        return False

    def _admit_globals(self, msg: GlobalMessage, data: bytes) -> bool:
        added = False
        origin = msg.robot_id
        for k, (g, raw) in self.globals.add(origin, msg.keyframe_id, (msg, data)):
            added = self._collect(lambda g=g: self.server.handle(g)) or added
            if origin != self.me:
                self.first_known.setdefault((origin, k), self.env.now)
            self.globals.items[origin][k] = raw  # what is gossiped on: the bytes as received
        if added or self._pending_loops:
            added = self._place_pending() or added
        return added

    def _collect(self, step) -> bool:
        """Run a PeerServer step; loops it verified become this robot's loop items."""
        added = step()
        loops = self.server.rec.loops  # this robot's own verifications only
        names = self.mesh.names
        for lr in loops[self._n_loops_seen:]:
            if lr.T_a_b is None:
                continue
            ra, rb = names.index(lr.robot_a), names.index(lr.robot_b)
            T_B_C = self.server.T_B_C
            T = T_B_C[ra] @ lr.T_a_b @ np.linalg.inv(T_B_C[rb])
            seq = len(self.loops.items[self.me])
            lm = LoopMessage(self.me, seq, ra, lr.kf_a, rb, lr.kf_b, T, lr.inliers, self.env.now)
            self.loops.add(self.me, seq, lm.encode())
            self.knowledge[(self.me, seq)] = {self.me: self.env.now}
            self.counts.loops_verified += 1
        self._n_loops_seen = len(loops)
        return bool(added)

    def _admit_loops(self, msg: LoopMessage) -> bool:
        held = self.loops.add(msg.verifier, msg.seq, msg.encode())
        for seq, _ in held:
            self.knowledge.setdefault((msg.verifier, seq), {})[self.me] = self.env.now
        new = [LoopMessage.decode(b) for _, b in held]
        self.counts.loops_received += len(new)
        self._pending_loops.extend(new)
        return self._place_pending()

    def _place_pending(self) -> bool:
        """Loops of others whose two keyframes this robot now has go into its pose graph."""
        added, keep = False, []
        srv = self.server
        for lm in self._pending_loops:
            if srv.knows(lm.robot_a, lm.kf_a) and srv.knows(lm.robot_b, lm.kf_b):
                d = srv.graph.add_loop(lm.robot_a, lm.kf_a, lm.robot_b, lm.kf_b, lm.T_a_b,
                                       inliers=int(lm.inliers))
                added = added or d.accepted
            else:
                keep.append(lm)
        self._pending_loops = keep
        return added

    # -- optimisation and results ------------------------------------------------------------------
    def _optimise(self) -> None:
        from mrsim.decentral.election import results_for

        self.server.graph.update()
        self.server.state.optimisations += 1
        self.counts.optimisations += 1
        self.dirty = False
        seq = result_sequence(self.env.now, self.me)
        members = [r for r in self.mesh.component_of(self.me) if r < self.n]
        for m, res in results_for(self.server, self.me, members, seq):
            if m == self.me:
                self.apply_result(res)
            else:
                self.counts.results_sent += 1
                self._send(m, "correction", seq, res.encode())

    def apply_result(self, res: ResultMessage) -> None:
        from mrsim.robot.process import apply_correction

        seq = res.corrections[0].sequence
        if seq <= self.team_seq:
            return
        self.team_seq = seq
        self.counts.results_applied += 1
        self.team = {c.robot_id: c.T_map_odom for c in res.corrections}
        for c in res.corrections:
            if c.robot_id == self.me:
                apply_correction(self.state, c)
        self.team.setdefault(self.me, self.state.T_fix_odom)


def result_sequence(t_s: float, optimiser: int) -> int:
    """Results of every optimiser in one order: by time (0.1 ms), then optimiser id."""
    return (int(round(t_s * 1e4)) * 64 + optimiser) % (1 << 32)
