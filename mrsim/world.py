"""Build and run the SimPy world: robots, their uplinks/downlinks, the server."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrsim.config.scenario import Scenario
from mrsim.recorder import MessageRecord, Recorder


@dataclass
class SimOutcome:
    recorder: Recorder
    states: list  # RobotState per robot
    server: object
    uplinks: list
    downlinks: list
    senders: list
    end_s: float
    final_kf_poses: dict = field(default_factory=dict)  # robot -> kf -> T_map_body
    exchanges: list = field(default_factory=list)  # per robot, mrsim.robot.exchange


def _descriptor_info(name: str):
    from descriptors import default_registry

    return default_registry().info(name)


def robot_states(prepared) -> list:
    """A fresh ``RobotState`` per prepared robot."""
    from mrsim.robot.process import RobotState

    out = []
    for p in prepared:
        cam = p.features.camera
        out.append(RobotState(
            p.spec.name, p.robot_id, p.sequence.name, p.spec.start_offset_s, p.frames,
            p.t_data_s, p.T_gt, p.T_odom, p.keyframes, cam.T_B_C, cam.K))
    return out


def make_loop_truth(states):
    """``loop_truth(ra, ka, rb, kb, T_ca_cb)``: an accepted loop is true when its relative pose
    matches ground truth (within 1 m and 10 degrees)."""

    def loop_truth(ra, ka, rb, kb, T_ca_cb):
        sa, sb = states[ra], states[rb]
        Ta = sa.T_world_body_gt[sa.kf_frame_pos[ka]] @ sa.T_B_C
        Tb = sb.T_world_body_gt[sb.kf_frame_pos[kb]] @ sb.T_B_C
        T_gt = np.linalg.inv(Ta) @ Tb
        err = np.linalg.inv(T_gt) @ T_ca_cb
        ang = np.degrees(np.arccos(np.clip((np.trace(err[:3, :3]) - 1) / 2, -1, 1)))
        return bool(np.linalg.norm(err[:3, 3]) < 1.0 and ang < 10.0)

    return loop_truth


def simulate(sc: Scenario, prepared, robot_rngs, server_rngs) -> SimOutcome:
    import simpy

    from mrsim.messages import descriptor_code
    from mrsim.network import LinkFactory, link_timeline, sample_queues
    from mrsim.robot.process import handle_downlink, robot_process
    from mrsim.robot.sender import Outgoing, Sender
    from mrsim.server.bow_memo import BowMemo
    from mrsim.server.process import Server
    from mrsim.server.bow.loading import load_vocabulary

    env = simpy.Environment()
    rec = Recorder()
    info = _descriptor_info(sc.descriptor)
    code = descriptor_code(sc.descriptor)
    names = [p.spec.name for p in prepared]
    links = LinkFactory(env, sc, server_rngs["medium"])
    inbox = simpy.Store(env)
    states, uplinks, downlinks, senders, exchanges = [], [], [], [], []

    states.extend(robot_states(prepared))

    loop_truth = make_loop_truth(states)

    down_senders: list = []

    def downlink_sender(kind: str):
        def send(robot: int, data: bytes, seq: int) -> None:
            rec_m = MessageRecord(names[robot], kind, seq, len(data), None, t_made_s=env.now)
            rec.messages.append(rec_m)
            down_senders[robot].offer(Outgoing(seq, data, rec_m))
        return send

    vocabulary = BowMemo.for_stores(load_vocabulary(sc.descriptor), [p.features for p in prepared])
    server = Server(
        env, sc.server, names, [s.T_B_C for s in states], [s.K for s in states], info.binary,
        code, vocabulary, rec, server_rngs["server"], downlink_sender("correction"),
        loop_truth, exchange=sc.exchange, send_request=downlink_sender("request"),
    )

    for p, rngs, state in zip(prepared, robot_rngs, states):
        if sc.exchange.strategy == "two-stage":
            up, *streams = links.uplink_streams(p.spec, rngs["uplink"])
        else:
            up = links.uplink(p.spec, rngs["uplink"])
            streams = [up]
        down = links.downlink(p.spec, rngs["downlink"])
        uplinks.append(up)
        downlinks.append(down)
        exchange = make_exchange(env, sc, state, streams, inbox, rec, vocabulary)
        senders.append(exchange.sender)
        exchanges.append(exchange)

        def delivered_down(item, t, _state=state, _exchange=exchange):
            handle_downlink(_state, _exchange, item.data, rec, env.now)

        down_senders.append(Sender(env, down, "fifo", 1, delivered_down))
        env.process(robot_process(env, state, exchange, p.features, sc.features, code, info.bits,
                                  rngs["depth"], rec))

    for _ in range(sc.server.workers):  # one modelled core each, all taking from the inbox
        env.process(server.process(inbox))
    end_s = max(float(s.t_sim_s(len(s.frame_index) - 1)) for s in states)
    samples: list = []
    env.process(sample_queues(env, names, uplinks, downlinks, samples, period_s=0.5))
    env.run(until=end_s + sc.server.drain_s + 1e-6)
    final = server.final_poses()
    vocabulary.save()
    rec.link_samples = link_timeline(samples, rec.messages)
    return SimOutcome(rec, states, server, uplinks, downlinks, senders, end_s, final,
                      exchanges=exchanges)


def make_exchange(env, sc: Scenario, state, streams, inbox, rec: Recorder, vocabulary):
    """The robot's exchange strategy and its sender(s) (mrsim.robot.exchange). ``streams``: the
    uplink, or for two-stage its (global, answer) streams."""
    from mrsim.robot.exchange import AdaptiveExchange, FullExchange, TwoStageExchange
    from mrsim.robot.sender import Sender

    def delivered_up(item, t):
        if item.meta is not None:
            item.meta.delivered = True
        inbox.put(item.data)

    def sent_hook(item):
        if item.meta is not None:
            item.meta.sent = True

    ex = sc.exchange
    uplink = streams[0]
    if ex.strategy == "two-stage":
        main = Sender(env, uplink, sc.send.policy, sc.send.max_backlog, delivered_up,
                      on_transmit=sent_hook)
        answers = Sender(env, streams[-1], "drop-oldest", ex.answer_backlog, delivered_up)
        return TwoStageExchange(env, state, main, answers, rec, vocabulary, ex)
    if ex.strategy == "adaptive":
        holder: list = []

        def transmitted(item):
            sent_hook(item)
            holder[0].transmitted(item)

        def delivered(item, t):
            delivered_up(item, t)
            holder[0].delivered(item, t)

        main = Sender(env, uplink, sc.send.policy, sc.send.max_backlog, delivered,
                      on_transmit=transmitted,
                      on_left_queue=lambda it, t: holder[0].left_queue(it, t))
        odometry = Sender(env, uplink, "fifo", 1, delivered_up)
        holder.append(AdaptiveExchange(env, state, main, odometry, rec, ex))
        return holder[0]
    main = Sender(env, uplink, sc.send.policy, sc.send.max_backlog, delivered_up,
                  on_transmit=sent_hook)
    return FullExchange(env, state, main, rec, ex.compression)
