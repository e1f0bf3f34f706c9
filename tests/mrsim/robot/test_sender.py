import numpy as np
import pytest
import simpy

from netmodels import Link
from mrsim.recorder import MessageRecord
from mrsim.robot.sender import Outgoing, Sender


def _stream(policy, link_spec, n=20, period_s=0.1, size=10_000, backlog=1):
    env = simpy.Environment()
    link = Link(env, link_spec, np.random.default_rng(0), "up")
    delivered = []
    sender = Sender(env, link, policy, backlog, lambda it, t: delivered.append((it.msg_id, t)))
    records = []

    def robot(env):
        for i in range(n):
            rec = MessageRecord("r", "keyframe", i, size, None, t_made_s=env.now)
            records.append(rec)
            sender.offer(Outgoing(i, b"x" * size, rec))
            yield env.timeout(period_s)

    env.process(robot(env))
    env.run(until=1000)
    return delivered, records, link


def test_unlimited_link_delivers_everything_at_once():
    for policy in ("fifo", "drop-oldest", "latest-only"):
        delivered, records, _ = _stream(policy, "unlimited")
        assert [i for i, _ in delivered] == list(range(20))
        assert all(r.outcome == "delivered" for r in records)


def test_latest_only_keeps_the_newest_and_never_builds_a_backlog():
    # 10 kB every 0.1 s = 800 kbit/s offered on a 200 kbit/s link
    delivered, records, link = _stream("latest-only", "200kbps")
    ids = [i for i, _ in delivered]
    assert ids == sorted(ids) and ids[0] == 0 and ids[-1] == 19
    dropped = [r for r in records if r.outcome == "dropped-by-sender"]
    assert len(dropped) + len(delivered) == 20 and len(dropped) >= 10
    # each delivered message waited at most one message time beside the one on the wire
    wire_s = 10_000 * 1.03 * 8 / 200e3
    lat = [t - records[i].t_made_s for i, t in delivered]
    assert max(lat) < 2 * wire_s + 0.01


def test_fifo_delivers_all_but_late():
    delivered, records, _ = _stream("fifo", "200kbps")
    assert len(delivered) == 20
    lat = [t - records[i].t_made_s for i, t in delivered]
    assert lat[-1] > 5 * lat[0]  # the backlog grows without bound


@pytest.mark.parametrize("backlog", [1, 3])
def test_drop_oldest_bounds_the_backlog(backlog):
    delivered, records, _ = _stream("drop-oldest", "200kbps", backlog=backlog)
    waits = [t - records[i].t_made_s for i, t in delivered]
    wire_s = 10_000 * 1.03 * 8 / 200e3
    assert max(waits) < (backlog + 1) * wire_s + 0.05
