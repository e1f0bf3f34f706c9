"""The server's side of the two-stage exchange (issue 13), on a scripted server: what it requests,
and which candidates a keyframe it holds is verified against."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import simpy

from mrsim.server.two_stage import TwoStage


class _Server:
    """Just what TwoStage uses: admit() answers scripted candidates, verify_candidates() records."""

    def __init__(self, candidates: dict, limited: bool = False):
        self.env = simpy.Environment()
        self.inbox = simpy.Store(self.env)
        self.state = SimpleNamespace(keyframes={})
        self.budget = SimpleNamespace(limited=limited, take=lambda *a: True)
        self.scripted = candidates
        self.verified: list[tuple[tuple[int, int], list]] = []

    def admit(self, msg, bow, full):
        key = (msg.robot_id, msg.keyframe_id)
        kf = SimpleNamespace(robot=key[0], kf_id=key[1], full=None, bow=bow)
        self.state.keyframes[key] = kf
        return kf, self.scripted.get(key, []), 1.0

    def verify_candidates(self, kf, candidates, norm, charge=True):
        held = [k for k, _ in candidates if self.state.keyframes[k].full is not None]
        self.verified.append(((kf.robot, kf.kf_id), held))
        return False


def _msg(robot, kf):
    return SimpleNamespace(robot_id=robot, keyframe_id=kf, word_ids=np.array([1, 2], np.int32),
                           weights=np.array([0.5, 0.5]))


def _run(limited: bool):
    # (1, 1)'s candidates, best first: (0, 2) (never fetched yet), then (0, 0) (held by then)
    srv = _Server({(1, 0): [((0, 0), 0.9)], (1, 1): [((0, 2), 0.8), ((0, 0), 0.7)]}, limited)
    requests = []
    spec = SimpleNamespace(request_timeout_s=10.0, request_per_kind=1, pending_per_pair=1)
    ts = TwoStage(srv, spec, lambda r, data, seq: requests.append(r))
    srv.two_stage = ts
    for key in [(0, 0), (0, 1), (0, 2), (1, 0)]:
        ts.on_global(_msg(*key))
    for key in [(0, 0), (1, 0)]:  # the answers of (1, 0)'s query
        ts.on_answer(_msg(*key))
    ts.on_global(_msg(1, 1))
    for key in [(0, 2), (1, 1)]:
        ts.on_answer(_msg(*key))
    return srv, ts, requests


def test_a_held_keyframe_is_verified_against_every_held_candidate_once():
    srv, ts, requests = _run(limited=False)
    assert requests  # (1, 0) asked for itself and (0, 0); (1, 1) for itself and (0, 2) only
    assert ts.keyframes_requested == 4
    got = dict(srv.verified)
    assert got[(1, 0)] == [(0, 0)]
    assert got[(1, 1)] == [(0, 2), (0, 0)]  # (0, 0) came free: nothing was requested for it
    assert ts.free_verifications == 1
    # keyframes fetched as candidates were matched against their own candidates too, once each
    assert [k for k, _ in srv.verified].count((0, 0)) == 1 and (0, 2) in got
    assert len(srv.verified) == len(set(k for k, _ in srv.verified))


def test_under_a_budget_only_the_requested_candidates_are_verified():
    srv, ts, _ = _run(limited=True)
    got = dict(srv.verified)
    assert got[(1, 1)] == [(0, 2)]
    assert (0, 0) not in got and ts.free_verifications == 0
