"""Unit tests of the run pipeline's modules on small hand-built inputs (the end-to-end tests
run them all together on tiny.yaml): the recorder, network (link timeline, queue sampling,
link checks), the robot process (replay, downlink handling), evaluate (trajectories, message
accounting, summaries) and outputs (CSV and TUM files)."""

from __future__ import annotations

import csv
from types import SimpleNamespace

import numpy as np
import pytest
import simpy

from mrsim.recorder import (
    DOWNLINK_KINDS,
    MESSAGE_KINDS,
    UPLINK_KINDS,
    KeyframeRecord,
    LinkSample,
    LoopRecord,
    MessageRecord,
    Recorder,
)


def _T(x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = x, y
    return T


# --- recorder ------------------------------------------------------------------------------


def test_message_kinds_split_into_up_and_down():
    assert set(UPLINK_KINDS) | set(DOWNLINK_KINDS) == set(MESSAGE_KINDS)
    assert not set(UPLINK_KINDS) & set(DOWNLINK_KINDS)
    rec = Recorder()
    assert (rec.messages, rec.loops, rec.decode_errors, rec.log) == ([], [], 0, [])
    assert Recorder().messages is not rec.messages  # no shared default list


# --- network: the link timeline --------------------------------------------------------------


def test_link_timeline_accumulates_offered_delivered_and_dropped_bytes():
    from mrsim.network import link_timeline

    msgs = [
        MessageRecord("a", "keyframe", 0, 100, 1.0, 2.0, "delivered", t_made_s=1.0),
        MessageRecord("a", "keyframe", 1, 50, 3.0, None, "lost", t_made_s=3.0),
        MessageRecord("a", "keyframe", 2, 70, None, None, "dropped-by-sender", t_made_s=4.0),
        MessageRecord("a", "correction", 0, 9, 2.5, 2.6, "delivered", t_made_s=2.5),
    ]
    samples = [("a", "up", t, 0) for t in (0.5, 1.0, 2.0, 3.5, 5.0)] + [("a", "down", 3.0, 1)]
    rows = link_timeline(samples, msgs)
    assert all(isinstance(r, LinkSample) for r in rows)
    up = [(r.t_s, r.offered_bytes, r.delivered_bytes, r.dropped_bytes) for r in rows
          if r.direction == "up"]
    assert up == [(0.5, 0, 0, 0), (1.0, 100, 0, 0), (2.0, 100, 100, 0), (3.5, 150, 100, 50),
                  (5.0, 220, 100, 120)]
    down = [r for r in rows if r.direction == "down"][0]
    assert (down.offered_bytes, down.delivered_bytes, down.queue_bytes) == (9, 9, 1)


def test_link_timeline_of_a_robot_that_sent_nothing_is_zeros():
    from mrsim.network import link_timeline

    rows = link_timeline([("b", "up", 1.0, 0)], [])
    assert [(r.offered_bytes, r.delivered_bytes, r.dropped_bytes) for r in rows] == [(0, 0, 0)]


def test_sample_queues_records_every_link_each_period():
    from mrsim.network import sample_queues

    env = simpy.Environment()
    up, down = SimpleNamespace(queue_bytes=7), SimpleNamespace(queue_bytes=0)
    samples: list = []
    env.process(sample_queues(env, ["a"], [up], [down], samples, period_s=0.5))
    env.run(until=1.2)
    assert samples == [("a", "up", 0, 7), ("a", "down", 0, 0), ("a", "up", 0.5, 7),
                       ("a", "down", 0.5, 0), ("a", "up", 1.0, 7), ("a", "down", 1.0, 0)]


def _scenario(**network):
    from mrsim.config.scenario import scenario_from_dict

    robots = network.pop("robots", [{"name": "a"}, {"name": "b"}])
    return scenario_from_dict({"name": "t", "robots": robots, "network": network})


def test_link_factory_builds_one_link_per_robot_and_direction():
    from mrsim.network import LinkFactory

    env = simpy.Environment()
    sc = _scenario(uplink="128kbps", downlink="1Mbps")
    links = LinkFactory(env, sc, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    a, b = sc.robots
    up_a, up_b, down_a = links.uplink(a, rng), links.uplink(b, rng), links.downlink(a, rng)
    assert up_a is not up_b and up_a.rate_bps == 128e3 and down_a.rate_bps == 1e6


def test_a_shared_medium_refuses_per_robot_uplinks():
    from mrsim.errors import ConfigError
    from mrsim.network import LinkFactory

    sc = _scenario(medium="shared", uplink="1Mbps",
                   robots=[{"name": "a", "uplink": "64kbps"}, {"name": "b"}])
    with pytest.raises(ConfigError, match=r"robots\[0\].uplink: per-robot uplinks"):
        LinkFactory(simpy.Environment(), sc, np.random.default_rng(0))


# --- robot process -------------------------------------------------------------------------


def _state(n: int = 5, keyframes=(0, 2, 4), start_offset_s: float = 1.0):
    from mrsim.robot.process import RobotState

    T_gt = np.stack([_T(x=0.1 * i) for i in range(n)])
    return RobotState("a", 0, "MH_01", start_offset_s, np.arange(n), np.arange(n) * 0.5 + 10.0,
                      T_gt, T_gt.copy(), np.asarray(keyframes), np.eye(4), np.eye(3))


class _Features:
    def get(self, frame: int):
        return SimpleNamespace(keypoints_xy=np.zeros((2, 2), np.float32),
                               depth_m=np.ones(2, np.float32),
                               descriptors=np.zeros((2, 32), np.uint8), frame=frame)


class _Exchange:
    def __init__(self):
        self.keyframes, self.requests = [], []

    def on_keyframe(self, msg, kf_rec):
        self.keyframes.append((msg.keyframe_id, kf_rec.t_s))

    def on_request(self, ids):
        self.requests.append(tuple(ids))


def test_robot_process_replays_at_the_sequence_times_and_records_keyframes(monkeypatch):
    import mrsim.robot.process as process

    monkeypatch.setattr(process, "noisy_points3d", lambda f, K, spec, rng: np.zeros((2, 3)))
    env, state, ex, rec = simpy.Environment(), _state(), _Exchange(), Recorder()
    env.process(process.robot_process(env, state, ex, _Features(), None, 1, 256,
                                      np.random.default_rng(0), rec))
    env.run()
    assert ex.keyframes == [(0, 1.0), (1, 2.0), (2, 3.0)]  # start offset + data time
    assert [(k.kf_id, k.frame_index) for k in rec.keyframes] == [(0, 0), (1, 2), (2, 4)]
    assert state.kf_frame_pos == {0: 0, 1: 2, 2: 4}
    np.testing.assert_array_equal(state.T_online_body, state.T_odom_body)  # no correction yet
    assert state.t_sim_s(4) == pytest.approx(3.0)


def test_downlink_corrections_apply_newest_first_and_bad_bytes_are_counted():
    from mrsim.messages import CorrectionMessage, RequestMessage
    from mrsim.robot.process import handle_downlink

    state, ex, rec = _state(), _Exchange(), Recorder()
    handle_downlink(state, ex, CorrectionMessage(0, 2, 4, 1, _T(x=1.0)).encode(), rec, 1.0)
    handle_downlink(state, ex, CorrectionMessage(0, 1, 3, 1, _T(x=5.0)).encode(), rec, 2.0)
    assert state.T_fix_odom[0, 3] == 1.0 and state.corrections_applied == 1  # older ignored
    handle_downlink(state, ex, RequestMessage(0, 0, (2, 3)).encode(), rec, 3.0)
    assert ex.requests == [(2, 3)]
    handle_downlink(state, ex, b"\x00garbage", rec, 4.0)
    handle_downlink(state, ex, CorrectionMessage(7, 9, 0, 0, np.eye(4)).encode(), rec, 5.0)
    assert rec.robot_decode_errors == 2 and state.corrections_applied == 1
    assert rec.log[-1] == "5.000s: a rejected a message for robot 7"


# --- evaluate ------------------------------------------------------------------------------


def test_final_trajectory_interpolates_keyframe_corrections():
    from mrsim.evaluate import _final_trajectory

    state = _state(n=5)
    state.kf_frame_pos = {0: 0, 1: 4}
    assert np.array_equal(_final_trajectory(state, {}), state.T_odom_body)  # never corrected
    shift = _T(x=2.0)
    final = _final_trajectory(state, {0: shift @ state.T_odom_body[0],
                                      1: shift @ state.T_odom_body[4]})
    np.testing.assert_allclose(final, shift @ state.T_odom_body, atol=1e-12)
    final = _final_trajectory(state, {0: state.T_odom_body[0], 1: shift @ state.T_odom_body[4]})
    np.testing.assert_allclose(final[2, 0, 3] - state.T_odom_body[2, 0, 3], 1.0, atol=1e-9)


def test_kind_accounting_counts_made_sent_delivered_and_bytes_per_kind():
    from mrsim.evaluate import _bits_per_feature, kind_accounting
    from mrsim.results import MessageCounts

    msgs = [MessageRecord("a", "keyframe", 0, 1000, 1.0, 1.5, "delivered", n_features=100),
            MessageRecord("a", "keyframe", 1, 800, None, None, "dropped-by-sender",
                          n_features=80),
            MessageRecord("a", "keyframe", 2, 600, 2.0, None, "lost", n_features=50),
            MessageRecord("a", "correction", 0, 20, 1.6, 1.7, "delivered"),
            MessageRecord("b", "keyframe", 0, 999, 1.0, 1.2, "delivered")]
    sent, counts = kind_accounting(msgs, "a")
    assert sent == {"keyframe": 1600, "global": 0, "odometry": 0, "request": 0,
                    "correction": 20}
    assert counts["keyframe"] == MessageCounts(made=3, sent=2, delivered=1)
    assert counts["correction"] == MessageCounts(1, 1, 1)
    assert _bits_per_feature(msgs[:3]) == pytest.approx(1600 * 8 / 150)  # sent ones only
    assert _bits_per_feature([]) is None


def test_rpe_of_a_path_shorter_than_a_metre_is_none():
    from mrsim.evaluate import _rpe

    t = np.arange(5) * 0.1
    T = np.stack([_T(x=0.01 * i) for i in range(5)])
    assert _rpe(t, T, T) == (None, None)


def test_loop_records_are_frozen_into_the_result():
    import dataclasses

    from mrsim.results import Loop

    rec = LoopRecord(3.0, "a", 1, "b", 7, "inter", 40, True, "", True, 0.25, np.eye(4))
    lp = Loop.from_record(rec)
    rec.accepted = False  # PCM may still change the live record during a run
    assert lp.accepted and (lp.robot_a, lp.kf_b, lp.inliers, lp.score) == ("a", 7, 40, 0.25)
    with pytest.raises(dataclasses.FrozenInstanceError):
        lp.accepted = False


# --- outputs -------------------------------------------------------------------------------


def test_write_tables_writes_every_csv_with_its_header(tmp_path):
    from mrsim.outputs import write_tables
    from mrsim.results import Loop

    rec = Recorder()
    rec.messages = [MessageRecord("a", "keyframe", 0, 100, 1.0, None, "lost")]
    rec.link_samples = [LinkSample("a", "up", 0.5, 10, 100, 0, 0)]
    rec.keyframes = [KeyframeRecord("a", 0, 3, 1.0, True, False, (1.0, 2.0, 3.0))]
    loops = (Loop(2.0, "a", 0, "b", 4, "inter", 33, True, "", False, 0.125),)
    write_tables(tmp_path, rec, loops)

    def rows(name):
        with open(tmp_path / name, newline="") as f:
            return list(csv.reader(f))

    assert rows("messages.csv") == [
        ["robot", "kind", "id", "size_bytes", "t_sent_s", "t_delivered_s", "outcome"],
        ["a", "keyframe", "0", "100", "1.000000", "", "lost"]]
    assert rows("loops.csv")[1] == ["2.000000", "a", "0", "b", "4", "inter", "33", "1", "",
                                    "0", "0.1250"]
    assert rows("link_timeline.csv")[1] == ["a", "up", "0.500000", "10", "100", "0", "0"]
    assert rows("keyframes.csv")[1] == ["a", "0", "3", "1.000000", "1", "0", "1.0000",
                                        "2.0000", "3.0000"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "keyframes.csv", "link_timeline.csv", "loops.csv", "messages.csv"]  # no temp files
    assert all((p.stat().st_mode & 0o777) == 0o644 for p in tmp_path.iterdir())


def test_write_trajectory_is_a_tum_file_that_reads_back(tmp_path):
    from mrsim.data.tum import read_tum
    from mrsim.outputs import write_trajectory

    t = np.array([0.0, 0.5, 1.0])
    T = np.stack([_T(x=i, yaw=0.1 * i) for i in range(3)])
    write_trajectory(tmp_path / "traj" / "a_final.tum", t, T)
    back = read_tum(tmp_path / "traj" / "a_final.tum")
    np.testing.assert_allclose(back.positions_xyz, T[:, :3, 3], atol=1e-9)
    assert len(back.t_ns) == 3


def test_check_out_dir_accepts_new_and_existing_folders_and_creates_nothing(tmp_path):
    from mrsim.outputs import check_out_dir

    assert check_out_dir(tmp_path) == tmp_path
    assert check_out_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()
