"""Build and run a decentralised team: robots, their agents, the mesh; no server.

Returns a :class:`DecentralOutcome` that ``mrsim.evaluate`` reads like a centralised run's
``SimOutcome`` (its ``server`` is the final merged estimate, its per-robot ``uplinks`` the sum
of every link the robot transmits on), plus what only a mesh has: agents, beliefs over time,
contacts and components (``mrsim.decentral.metrics`` turns them into summary fields).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field

import numpy as np

from mrsim.errors import ConfigError


@dataclass
class MergedServerView:
    """What ``mrsim.evaluate`` asks of a server, for the team's final merged estimate."""

    graph: object
    state: object
    budget: object
    two_stage: object = None


@dataclass
class _State:
    keyframes: dict
    optimisations: int
    late_keyframes: int


@dataclass
class _Budget:
    refused: int


@dataclass(frozen=True)
class RadioStats:
    """The counters ``mrsim.evaluate`` reads of an uplink, summed over a node's links."""

    wire_bytes_sent: int
    wire_bytes_in_flight: int
    wire_bytes_retransmitted: int
    bytes_offered: int


class RadioView:
    def __init__(self, links):
        self.links = links

    @property
    def stats(self) -> RadioStats:
        s = [lk.stats for lk in self.links]
        return RadioStats(*(int(sum(getattr(x, f) for x in s)) for f in
                            ("wire_bytes_sent", "wire_bytes_in_flight",
                             "wire_bytes_retransmitted", "bytes_offered")))


@dataclass
class DecentralOutcome:
    recorder: object
    states: list
    server: MergedServerView
    uplinks: list
    downlinks: list
    senders: list
    end_s: float
    final_kf_poses: dict = field(default_factory=dict)
    exchanges: list = field(default_factory=list)
    agents: list = field(default_factory=list)
    mesh: object = None
    beliefs: list = field(default_factory=list)  # BeliefSample, every second, every robot
    knowledge: dict = field(default_factory=dict)  # loop -> {robot: t known}
    loop_keys: list = field(default_factory=list)  # (verifier, seq, LoopMessage)
    first_known: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)


def isolated_robots(sc, states) -> list[str]:
    """Robots whose component never holds another robot over the run (sampled at
    ``mesh.update_s``, as the simulation sees it)."""
    from mrsim.decentral.mesh import Positions, components, within_range

    pos = Positions(states, sc.mesh.radios)
    n = len(states)
    end = max(float(s.t_sim_s(len(s.frame_index) - 1)) for s in states)
    met = np.zeros(n, bool)
    relays = sc.mesh.relays
    names = [s.name for s in states] + [r.name for r in sc.mesh.radios]
    relay = np.array([relays is None or x in relays for x in names])
    rng_m = sc.mesh.effective_range_m()
    for t in np.arange(0.0, end + sc.mesh.update_s, sc.mesh.update_s):
        adj = within_range(pos.distances(float(t)), rng_m)
        for comp in components(_relay_only(adj, relay, n)):
            robots = [v for v in comp if v < n]
            if len(robots) > 1:
                met[robots] = True
        if met.all():
            break
    return [states[i].name for i in range(n) if not met[i]]


def _relay_only(adj: np.ndarray, relay: np.ndarray, n: int) -> np.ndarray:
    """Adjacency where a radio that does not relay joins nothing."""
    out = adj.copy()
    for v in range(n, len(adj)):
        if not relay[v]:
            out[v, :] = out[:, v] = False
    return out


def simulate(sc, prepared, robot_rngs, server_rngs) -> DecentralOutcome:
    import simpy

    from mrsim.decentral.agent import Agent
    from mrsim.decentral.mesh import Mesh
    from mrsim.decentral.peer import PeerServer
    from mrsim.messages import descriptor_code
    from mrsim.recorder import Recorder
    from mrsim.robot.process import robot_process
    from mrsim.server.bow.loading import load_vocabulary
    from mrsim.world import _descriptor_info, make_loop_truth, robot_states

    env = simpy.Environment()
    rec = Recorder()
    info = _descriptor_info(sc.descriptor)
    code = descriptor_code(sc.descriptor)
    states = robot_states(prepared)
    warnings = []
    lonely = isolated_robots(sc, states)
    if lonely:
        line = (f"mesh: robot(s) {', '.join(lonely)} never come within mesh.range_m "
                f"{sc.mesh.effective_range_m():g} m of another robot (nor reach one through a "
                f"relay) during the run")
        if sc.mesh.on_isolated == "error":
            raise ConfigError(f"{line}; set mesh.on_isolated: alone to let each work alone, "
                              f"or give a longer range or relays")
        print(f"warning: {line}: they work alone", file=sys.stderr)
        warnings.append(line)
    mesh = Mesh(env, sc, states, server_rngs["medium"], rec)
    vocabulary = load_vocabulary(sc.descriptor)
    names = [s.name for s in states]
    loop_truth = make_loop_truth(states)
    two_stage = dataclasses.replace(sc.exchange, strategy="two-stage")
    verify_rngs = server_rngs["server"].spawn(len(states))
    knowledge: dict = {}
    first_known: dict = {}
    agents = []
    for p, rngs, state, vr in zip(prepared, robot_rngs, states, verify_rngs):
        holder: list = []
        server = PeerServer(
            p.robot_id, env, sc.server, names, [s.T_B_C for s in states], [s.K for s in states],
            info.binary, code, vocabulary, Recorder(), vr, lambda *a: None, loop_truth,
            exchange=two_stage, send_request=lambda r, d, q, h=holder: h[0].send_request(r, d, q))
        agent = Agent(env, p.robot_id, sc, mesh, state, server, vocabulary, rec, knowledge,
                      first_known)
        holder.append(agent)
        agents.append(agent)
        env.process(robot_process(env, state, agent, p.features, sc.features, code, info.bits,
                                  rngs["depth"], rec))

    def deliver(dst: int, payload) -> None:
        src, data = payload
        agents[dst].inbox.put(("wire", data, src))

    for a in agents:
        a.mesh_deliver = deliver
        env.process(a.process())
        env.process(a.ticker())
    env.process(mesh.process())
    beliefs: list = []

    def sample():
        while True:
            beliefs.extend(a.belief() for a in agents)
            yield env.timeout(1.0)

    env.process(sample())
    end_s = max(float(s.t_sim_s(len(s.frame_index) - 1)) for s in states)
    env.run(until=end_s + sc.server.drain_s + 1e-6)
    mesh.close(env.now)
    for a in agents:  # each robot's verifications (its own recorder), in time order
        rec.loops.extend(a.server.rec.loops)
        rec.log.extend(a.server.rec.log)
        rec.decode_errors += a.server.rec.decode_errors
    rec.loops.sort(key=lambda lr: lr.t_s)
    loop_keys = [(a.me, seq, b) for a in agents for seq, b in enumerate(a.loops.items[a.me])]
    graph, final = merged_estimate(sc, states, agents, loop_keys, rec)
    view = MergedServerView(
        graph, _State({(r, k): True for r, kf in final.items() for k in kf},
                      sum(a.server.state.optimisations for a in agents),
                      sum(a.server.state.late_keyframes for a in agents)),
        _Budget(sum(a.server.budget.refused for a in agents)))
    radios = [RadioView(mesh.links_from(i)) for i in range(len(states))]
    return DecentralOutcome(rec, states, view, radios, [], [], end_s, final, exchanges=agents,
                            agents=agents, mesh=mesh, beliefs=beliefs, knowledge=knowledge,
                            loop_keys=loop_keys, first_known=first_known, warnings=warnings)


def merged_estimate(sc, states, agents, loop_keys, rec):
    """The team's final merged estimate: every robot's keyframes and every loop verified by
    any robot in one pose graph, one final batch optimisation. Loop records take its verdict."""
    from mrsim.decentral.wire import LoopMessage
    from mrsim.server.posegraph import MultiRobotPoseGraph

    graph = MultiRobotPoseGraph(robust_kernel=sc.server.robust_kernel,
                                optimizer=sc.server.optimizer,
                                outlier_rejection=sc.server.outlier_rejection)
    for r, s in enumerate(states):
        for k in sorted(s.kf_frame_pos):
            graph.add_keyframe(r, k, s.T_odom_body[s.kf_frame_pos[k]])
    verdicts = {}
    for _, _, data in sorted(loop_keys, key=lambda x: LoopMessage.decode(x[2]).t_detected_s):
        lm = LoopMessage.decode(data)
        d = graph.add_loop(lm.robot_a, lm.kf_a, lm.robot_b, lm.kf_b, lm.T_a_b,
                           inliers=int(lm.inliers))
        verdicts[(lm.robot_a, lm.kf_a, lm.robot_b, lm.kf_b)] = d.loop_id
    final: dict = {}
    if any(s.kf_frame_pos for s in states):
        graph.update(final=True)
        for r, s in enumerate(states):
            final[r] = {k: graph.pose(r, k) for k in s.kf_frame_pos}
    names = [s.name for s in states]
    for lr in rec.loops:
        key = (names.index(lr.robot_a), lr.kf_a, names.index(lr.robot_b), lr.kf_b)
        if lr.T_a_b is not None and key in verdicts:
            status = graph.loop_status(verdicts[key])
            lr.accepted = status == "active"
            lr.reason = "" if lr.accepted else f"pose graph: {status}"
    return graph, final
