"""Issue 13: exchange strategies (robot side, server side), the adaptive controller, the
loop-closure budget and the scenario fields."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from mrsim.config.scenario import ExchangeSpec, load_scenario, scenario_from_dict
from mrsim.errors import ConfigError
from mrsim.messages import KeyframeMessage, RequestMessage
from mrsim.recorder import Recorder
from mrsim.robot.adaptive import AdaptiveController
from mrsim.robot.exchange import TwoStageExchange, top_words
from mrsim.robot.process import handle_downlink
from mrsim.server.bow import BowVector
from mrsim.server.budget import VerifyBudget

BASE = {"name": "t", "robots": [{"name": "r1"}, {"name": "r2"}]}


# -- scenario fields -------------------------------------------------------------------------

def test_defaults_keep_the_config_hash_and_new_values_change_it():
    base = scenario_from_dict(BASE)
    assert base.exchange == ExchangeSpec()
    assert "exchange" not in base.to_dict() or base.to_dict()["exchange"]["strategy"] == "full"
    from mrsim.config.schema import to_dict

    assert "exchange" not in to_dict(base, for_hash=True)  # every old run id stays
    two = scenario_from_dict(BASE, {"strategy": "two-stage"})
    lossless = scenario_from_dict(BASE, {"compression": "lossless"})
    budget = scenario_from_dict(BASE, {"server.verify_budget": 2})
    assert len({base.config_hash(), two.config_hash(), lossless.config_hash(),
                budget.config_hash()}) == 4
    assert scenario_from_dict(BASE, {"strategy": "full"}).config_hash() == base.config_hash()


@pytest.mark.parametrize("key,value,match", [
    ("strategy", "two-stag", "exchange.strategy: 'two-stag' is not allowed (did you mean "
                             "'two-stage'?); allowed: adaptive, full, two-stage"),
    ("compression", "lossles", "exchange.compression: 'lossles' is not allowed (did you mean "
                               "'lossless'?)"),
    ("exchange.strategie", "full", "did you mean 'exchange.strategy'"),
    ("exchange.global_words", 0, "at least 1"),
])
def test_bad_exchange_values_are_one_line(key, value, match):
    with pytest.raises(ConfigError) as e:
        scenario_from_dict(BASE, {key: value})
    assert match in str(e.value) and "\n" not in str(e.value)


def test_rendezvous_robots_are_checked_against_the_scenario(tmp_path):
    p = tmp_path / "w.csv"
    p.write_text("robot,t_start_s,t_end_s\nr1,0,5\nrx,1,2\n")
    with pytest.raises(ConfigError, match=r"network.uplink: .*w.csv: row 3: unknown robot 'rx'"):
        scenario_from_dict(BASE, {"link": f"128kbps,rendezvous={p}"})
    p.write_text("r1,0,5\n")
    with pytest.raises(ConfigError, match="no contact windows for robot 'r2'"):
        scenario_from_dict(BASE, {"link": f"128kbps,rendezvous={p}"})
    # a robot with its own uplink needs no windows in the shared file
    sc = scenario_from_dict(BASE, {"link": f"128kbps,rendezvous={p}",
                                   "robots.1.uplink": "128kbps"})
    assert sc.network.uplink.endswith("w.csv")
    with pytest.raises(ConfigError, match="row 1: t_end_s 1 is not after"):
        p.write_text("r1,5,1\n")
        scenario_from_dict(BASE, {"link": f"128kbps,rendezvous={p}"})


# -- robot side --------------------------------------------------------------------------------

class _Sink:
    def __init__(self):
        self.items = []
        self.dropped_by_sender = 0

    def offer(self, item):
        self.items.append(item)


def _two_stage(memory: int = 2):
    from mrsim.server.vocab_build import load_vocabulary

    env = SimpleNamespace(now=0.0)
    state = SimpleNamespace(name="r1", robot_id=0)
    spec = ExchangeSpec(strategy="two-stage", keyframe_memory=memory, global_words=16)
    rec = Recorder()
    ex = TwoStageExchange(env, state, _Sink(), _Sink(), rec, load_vocabulary("brief256"), spec)
    return ex, rec, state


def _kf(k: int) -> KeyframeMessage:
    rng = np.random.default_rng(k)
    return KeyframeMessage(0, k, k * 10**8, np.eye(4), rng.uniform(0, 700, (80, 2)).astype(np.float32),
                           rng.normal(size=(30, 3)).astype(np.float32),
                           rng.integers(0, 256, (80, 32), dtype=np.uint8), 2, 256)


def test_two_stage_robot_sends_globals_keeps_a_bounded_memory_and_answers():
    ex, rec, state = _two_stage(memory=2)
    for k in range(3):
        ex.on_keyframe(_kf(k), None)
    assert [m.kind for m in rec.messages] == ["global"] * 3
    assert all(m.size_bytes == 78 + 6 * 16 + 4 for m in rec.messages)
    assert list(ex.memory) == [1, 2]  # the oldest was forgotten
    handle_downlink(state, ex, RequestMessage(0, 1, (0, 2)).encode(), rec, 1.0)
    assert [i.msg_id for i in ex.answer_sender.items] == [2]
    assert ex.stats() == {"keyframes_requested": 2, "answers_sent": 1, "answers_unavailable": 1,
                          "answers_dropped_by_sender": 0}
    assert rec.messages[-1].kind == "keyframe" and rec.messages[-1].n_features == 80


def test_corrupted_or_misaddressed_downlink_messages_are_counted_and_dropped():
    ex, rec, state = _two_stage()
    ex.on_keyframe(_kf(0), None)
    data = bytearray(RequestMessage(0, 1, (0,)).encode())
    data[8] ^= 0x40
    handle_downlink(state, ex, bytes(data), rec, 1.0)
    handle_downlink(state, ex, b"\x00\x01", rec, 1.0)
    handle_downlink(state, ex, RequestMessage(5, 1, (0,)).encode(), rec, 1.0)  # another robot's
    assert rec.robot_decode_errors == 3 and not ex.answer_sender.items
    assert len(rec.log) == 3 and all("rejected" in line for line in rec.log)


def test_top_words_keeps_the_heaviest():
    bow = BowVector(np.array([1, 4, 9, 12], np.int32), np.array([0.1, 0.4, 0.2, 0.3]))
    ids, w = top_words(bow, 2)
    assert ids.tolist() == [4, 12] and w.tolist() == pytest.approx([4 / 7, 3 / 7])
    assert top_words(bow, 10)[0].tolist() == [1, 4, 9, 12]


# -- adaptive controller -----------------------------------------------------------------------

def test_adaptive_estimates_throughput_from_its_own_queue():
    c = AdaptiveController(latency_target_s=1.0, min_fraction=0.25)
    assert c.plan(0.0, 28_000, 100, 0).fraction == 1.0  # nothing measured: send everything
    c.on_left_queue(16_000, 0.0, 1.0)  # 16 kB left the queue 1 s after it was handed over
    assert c.rate_bps == pytest.approx(128_000)
    c.on_left_queue(16_000, 0.5, 2.0)  # it had to wait for the previous one: 1 s again
    assert c.rate_bps == pytest.approx(128_000)
    p = c.plan(0.25, 28_000, 100, 0)
    # budget: 128 kbit/s x 1 s x 0.8 = 12.8 kB -> (12800 - 100) / 27900 of the features
    assert p.send and p.fraction == pytest.approx(12_700 / 27_900)
    assert not c.plan(0.5, 28_000, 100, waiting_bytes=20_000).send  # the queue is full: skip


def test_adaptive_backs_off_when_latency_exceeds_the_target_and_floors_the_fraction():
    c = AdaptiveController(latency_target_s=1.0, min_fraction=0.25)
    c.on_left_queue(16_000, 0.0, 1.0)
    c.plan(0.0, 28_000, 100, 0)
    before = c.plan(0.25, 28_000, 100, 0).fraction
    c.on_delivered(3.0)
    assert c.plan(0.5, 28_000, 100, 0).fraction < before
    c.on_left_queue(1_000, 2.0, 3.0)  # a very slow link now
    assert c.plan(0.75, 28_000, 100, 0).fraction == 0.25


def test_adaptive_keeps_sending_on_a_link_too_slow_for_its_smallest_keyframe():
    """32 kbit/s and a 28 kB keyframe: even a quarter of it (7 kB, 1.75 s) misses the 1 s target.
    With nothing waiting it still goes, at the smallest size; behind a waiting one it is skipped.
    (Skipping it with an idle link stopped the robot's sends for the rest of the run.)"""
    c = AdaptiveController(latency_target_s=1.0, min_fraction=0.25)
    c.on_left_queue(16_000, 0.0, 4.0)
    assert c.rate_bps == pytest.approx(32_000)
    c.plan(4.0, 28_000, 100, 0)
    idle = c.plan(4.25, 28_000, 100, waiting_bytes=0)
    assert idle.send and idle.fraction == 0.25
    assert not c.plan(4.5, 28_000, 100, waiting_bytes=7_000).send


def test_adaptive_on_an_unlimited_link_sends_everything():
    c = AdaptiveController(1.0, 0.25)
    c.on_left_queue(28_000, 1.0, 1.0)  # left at once
    assert math.isinf(c.rate_bps)
    c.plan(1.0, 28_000, 100, 0)
    assert c.plan(1.25, 28_000, 100, 10**6) == c.plan(1.5, 28_000, 100, 10**6)
    assert c.plan(1.75, 28_000, 100, 10**6).fraction == 1.0


# -- loop-closure budget -----------------------------------------------------------------------

def test_budget_per_pair_over_a_sliding_period():
    b = VerifyBudget(2, 10.0)
    assert b.take(0, 1, 0.0) and b.take(1, 0, 1.0)  # either order is the same pair
    assert not b.take(0, 1, 5.0)
    assert b.take(0, 0, 5.0) and b.take(1, 2, 5.0)  # other pairs have their own budget
    assert b.take(0, 1, 10.0)  # the first one left the window
    assert b.refused == 1
    assert all(VerifyBudget(0, 10.0).take(0, 1, 0.0) for _ in range(100))


def test_tiny_scenario_loads_with_exchange_overrides():
    from pathlib import Path

    tiny = Path(__file__).resolve().parents[3] / "scenarios" / "tiny.yaml"
    sc = load_scenario(tiny, {"strategy": "adaptive", "exchange.latency_target_s": 0.5})
    assert sc.exchange.strategy == "adaptive" and sc.exchange.latency_target_s == 0.5


# -- server side -------------------------------------------------------------------------------

def _server(strategy: str = "two-stage"):
    import simpy

    from mrsim.config.scenario import ServerSpec
    from mrsim.server.process import Server
    from mrsim.server.vocab_build import load_vocabulary

    env = simpy.Environment()
    rec = Recorder()
    requests: list = []
    K = np.array([[458.0, 0, 367], [0, 457, 248], [0, 0, 1]])
    srv = Server(env, ServerSpec(), ["r1", "r2"], [np.eye(4)] * 2, [K] * 2, True, 2,
                 load_vocabulary("brief256"), rec, np.random.default_rng(0),
                 lambda r, d, s: None, lambda *a: True,
                 exchange=ExchangeSpec(strategy=strategy),
                 send_request=lambda r, d, s: requests.append((r, d)))
    inbox = simpy.Store(env)
    env.process(srv.process(inbox))
    return env, srv, inbox, rec, requests


def test_server_counts_and_drops_corrupted_answers_and_globals():
    from mrsim.messages import GlobalMessage

    env, srv, inbox, rec, _ = _server()
    g = GlobalMessage(0, 0, 0, np.eye(4), np.array([1, 2]), np.array([0.5, 0.5])).encode()
    answer = bytearray(_kf(0).encode("lossless"))
    answer[40] ^= 0xFF
    for data in (bytes(answer), g[:-1], b"MRKF" + bytes(10)):
        inbox.put(data)
    inbox.put(g)
    env.run(until=1.0)
    assert rec.decode_errors == 3 and len(rec.log) == 3
    assert (0, 0) in srv.state.keyframes  # the intact global was taken


def test_server_requests_candidates_and_verifies_when_answers_arrive():
    from mrsim.messages import GlobalMessage, RequestMessage, decode

    env, srv, inbox, rec, requests = _server()
    kf_a, kf_b = _kf(1), _kf(1)  # the same place seen by both robots
    bow = srv.vocab.transform(kf_a.descriptors)
    ids, w = top_words(bow, 64)
    inbox.put(GlobalMessage(0, 0, 0, np.eye(4), ids, w).encode())
    env.run(until=0.5)
    assert not requests  # nothing to compare with yet
    inbox.put(GlobalMessage(1, 0, 0, np.eye(4), ids, w).encode())
    env.run(until=1.0)
    asked = sorted((r, decode(d).keyframe_ids) for r, d in requests)
    assert asked == [(0, (0,)), (1, (0,))]  # the query's own keyframe and the candidate's
    assert all(isinstance(decode(d), RequestMessage) for _, d in requests)
    inbox.put(KeyframeMessage(0, 0, 0, np.eye(4), kf_a.keypoints_xy, kf_a.points3d_cam,
                              kf_a.descriptors, 2, 256).encode())
    inbox.put(KeyframeMessage(1, 0, 0, np.eye(4), kf_b.keypoints_xy, kf_b.points3d_cam,
                              kf_b.descriptors, 2, 256).encode())
    env.run(until=2.0)
    assert srv.two_stage.answers == 2
    assert len(rec.loops) == 1 and rec.loops[0].kind == "inter"  # verified once both arrived
    env.run(until=20.0)  # its timer fires after it was resolved: nothing happens
    assert srv.two_stage.queries_expired == 0 and len(rec.loops) == 1
