"""mrsim.decentral pure parts: connectivity, routes with relays, gossip bookkeeping, codecs."""

from __future__ import annotations

import numpy as np
import pytest

from mrsim.decentral.gossip import Holdings, to_send
from mrsim.decentral.mesh import components, shortest_path, within_range
from mrsim.decentral.peer import pair_rule
from mrsim.decentral.wire import HelloMessage, LoopMessage, ResultMessage, decode_any
from mrsim.messages import CodecError, CorrectionMessage


def _line(n: int) -> np.ndarray:
    """Nodes on a line 3 m apart: each reaches only its neighbours at 4 m range."""
    x = np.arange(n) * 3.0
    return within_range(np.abs(x[:, None] - x[None, :]), 4.0)


def test_range_and_components():
    adj = _line(4)
    assert not adj.diagonal().any()
    assert components(adj) == [(0, 1, 2, 3)]
    adj[1, 2] = adj[2, 1] = False
    assert components(adj) == [(0, 1), (2, 3)]


def test_routes_go_through_relays_only():
    adj = _line(4)
    every = np.ones(4, bool)
    assert shortest_path(adj, 0, 3, every) == [0, 1, 2, 3]
    assert shortest_path(adj, 3, 0, every) == [3, 2, 1, 0]
    no_relay_2 = every.copy()
    no_relay_2[2] = False
    assert shortest_path(adj, 0, 3, no_relay_2) is None
    assert shortest_path(adj, 0, 2, no_relay_2) == [0, 1, 2]  # a non-relay may still receive
    adj[0, 2] = adj[2, 0] = True
    assert shortest_path(adj, 0, 3, every) == [0, 2, 3]  # fewest hops


def test_holdings_admit_in_order_only():
    h = Holdings(2)
    assert h.add(0, 1, "b") == []  # ahead of a gap: waits
    assert h.counts() == (0, 0)
    assert h.add(0, 0, "a") == [(0, "a"), (1, "b")]
    assert h.add(0, 0, "a") == []  # duplicate
    assert h.counts() == (2, 0)


def test_one_custodian_sends_what_a_peer_lacks():
    held = {0: (5, 9, 3), 1: (5, 9, 3), 2: (5, 2, 3)}
    comp = (0, 1, 2)
    # robot 1's own items: robot 1 sends them, nobody else
    assert to_send(1, 2, 1, held, comp) and not to_send(0, 2, 1, held, comp)
    # origin 3 outside the component... (origin index 2 here is robot 2 itself: holds its own)
    assert not to_send(0, 2, 2, held, comp)
    held = {0: (5, 9, 7), 1: (5, 9, 7), 2: (5, 9, 3)}
    comp = (0, 1)  # robot 2 away: robot 0 (lowest holder) forwards its items to... none here
    assert not to_send(0, 1, 2, held, comp)  # peer 1 holds as much
    held[1] = (5, 9, 4)
    assert to_send(0, 1, 2, held, comp)


def test_pair_rule_verifies_every_pair_once():
    robots = range(3)
    for a in robots:
        for b in robots:
            verifiers = []
            for me in robots:
                # keyframe of a queried against an entry of b, and the reverse order
                for q, entry in ((a, b), (b, a)):
                    allow = pair_rule(me, q)
                    if allow is not False and allow((entry, 0)) and me in (a, b):
                        verifiers.append(me)
            assert set(verifiers) == {min(a, b)}


def test_codecs_round_trip_and_reject_corruption():
    T = np.eye(4)
    T[:3, 3] = [1.0, -2.0, 0.5]
    lm = LoopMessage(1, 7, 0, 12, 2, 40, T, 55, 12.25)
    back = decode_any(lm.encode())
    assert (back.verifier, back.seq, back.robot_a, back.kf_a, back.robot_b, back.kf_b,
            back.inliers) == (1, 7, 0, 12, 2, 40, 55)
    assert np.allclose(back.T_a_b, T) and back.t_detected_s == 12.25
    hello = decode_any(HelloMessage(2, (3, 0, 9), (1, 0, 0)).encode())
    assert hello.globals_held == (3, 0, 9) and hello.loops_held == (1, 0, 0)
    res = ResultMessage(0, 2, tuple(CorrectionMessage(j, 99, 5, 0, T) for j in range(3)))
    back = decode_any(res.encode())
    assert [c.robot_id for c in back.corrections] == [0, 1, 2]
    assert np.allclose(back.corrections[1].T_map_odom, T)
    for data in (lm.encode(), HelloMessage(0, (1,), (0,)).encode(), res.encode()):
        bad = bytearray(data)
        bad[len(bad) // 2] ^= 0xFF
        with pytest.raises(CodecError):
            decode_any(bytes(bad))
        with pytest.raises(CodecError):
            decode_any(data[:-3])
