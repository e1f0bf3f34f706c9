"""The server's side of the two-stage exchange: globals first, full keyframes on request.

A :class:`~mrsim.messages.GlobalMessage` adds its keyframe to the pose graph (its odometry pose)
and its signature to the place-recognition database, and is queried like a full keyframe. For
the best ``exchange.request_per_kind`` candidates of each kind (intra, inter) among the
``server.top_k``, within the loop-closure budget, the server requests, on each
robot's downlink, the full keyframes it does not hold yet: the query's own and the candidates'.
When every keyframe a query needs has arrived (``KeyframeMessage`` answers), it is verified as a
full keyframe would have been: against every one of its ``server.top_k`` candidates whose full
keyframe the server holds, not only the ones it requested. A keyframe that arrives as another
query's candidate (and has no query of its own waiting) is verified the same way against its own
candidates the server holds: every full keyframe the server receives is matched once against
its place-recognition candidates, as under ``full``, so a fetched keyframe serves every loop it
can. (With a loop-closure budget, only the requested candidates are verified: the budget is
charged per request.) A query still waiting ``exchange.request_timeout_s`` after its
request is verified with what has arrived (its own keyframe is needed) and forgotten; a keyframe
whose request went unanswered that long may be requested again by a later query. At most
``exchange.pending_per_pair`` queries of one robot pair wait at once: further candidates of the
pair are not requested until one is resolved, so the requests never outrun what the links carry
(the request-answer loop clocks itself).

Timers travel through the server's inbox (:class:`Timer` objects beside the message bytes), so
that everything the server does stays in its one SimPy process, in order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mrsim.messages import GlobalMessage, KeyframeMessage, RequestMessage
from mrsim.server.bow import BowVector


@dataclass
class Query:
    key: tuple[int, int]
    candidates: list
    norm: float
    needs: set = field(default_factory=set)
    pairs: set = field(default_factory=set)  # robot pairs of its candidates
    done: bool = False


@dataclass(frozen=True, eq=False)
class Timer:
    query: Query


def _pair(a: int, b: int) -> tuple[int, int]:
    return (min(a, b), max(a, b))


class TwoStage:
    def __init__(self, server, spec, send_request):
        self.server = server
        self.timeout_s = spec.request_timeout_s
        self.per_kind = spec.request_per_kind
        self.pending_per_pair = spec.pending_per_pair
        self._pending: dict[tuple[int, int], int] = {}  # robot pair -> queries waiting
        self.candidates_skipped_pending = 0
        self.send_request = send_request
        self._waiting: dict[tuple[int, int], list[Query]] = {}
        self._asked: dict[tuple[int, int], float] = {}  # key -> when it was last requested
        self._seq = 0
        self._candidates: dict[tuple[int, int], tuple[list, float]] = {}  # key -> top-k, norm
        self._own_waiting: set = set()  # keys whose own query waits for answers
        self._matched: set = set()  # keys verified against their own candidates
        self.free_verifications = 0  # of candidates held already (nothing requested for them)
        self.requests_sent = 0  # request messages
        self.keyframes_requested = 0  # keyframe ids in them
        self.answers = 0  # full keyframes received
        self.answers_unexpected = 0  # for a keyframe the server has no global of
        self.queries_expired = 0  # verified with part of their keyframes (or none)

    @staticmethod
    def is_timer(item) -> bool:
        return isinstance(item, Timer)

    # -- globals --------------------------------------------------------------------------------
    def on_global(self, msg: GlobalMessage) -> bool:
        srv = self.server
        bow = BowVector(msg.word_ids, msg.weights)
        kf, candidates, norm = srv.admit(msg, bow, None)
        self._candidates[(kf.robot, kf.kf_id)] = (candidates, norm)
        candidates = self._best_per_kind(kf.robot, candidates)
        candidates = [(key, s) for key, s in candidates if self._pair_free(kf.robot, key[0])]
        if srv.budget.limited:
            candidates = [(key, s) for key, s in candidates
                          if srv.budget.take(kf.robot, srv.state.keyframes[key].robot, srv.env.now)]
        if not candidates:
            return False
        q = Query((kf.robot, kf.kf_id), candidates, norm)
        q.pairs = {_pair(kf.robot, key[0]) for key, _ in candidates}
        for pair in q.pairs:
            self._pending[pair] = self._pending.get(pair, 0) + 1
        wanted = [q.key] + [key for key, _ in candidates]
        q.needs = {key for key in wanted if srv.state.keyframes[key].full is None}
        for key in q.needs:
            self._waiting.setdefault(key, []).append(q)
        self._own_waiting.add(q.key)
        self._request(sorted(q.needs))
        srv.env.process(self._timer(q))
        return False

    def _pair_free(self, a: int, b: int) -> bool:
        if self._pending.get(_pair(a, b), 0) < self.pending_per_pair:
            return True
        self.candidates_skipped_pending += 1
        return False

    def _best_per_kind(self, robot: int, candidates) -> list:
        """The best ``request_per_kind`` candidates of each kind (intra, inter), best first."""
        taken = {"intra": 0, "inter": 0}
        out = []
        for key, score in candidates:
            kind = "intra" if key[0] == robot else "inter"
            if taken[kind] < self.per_kind:
                taken[kind] += 1
                out.append((key, score))
        return out

    def _request(self, keys) -> None:
        now = self.server.env.now
        by_robot: dict[int, list[int]] = {}
        for r, k in keys:
            t = self._asked.get((r, k))
            if t is not None and now - t < self.timeout_s:
                continue  # asked recently: its answer may still come
            self._asked[(r, k)] = now
            by_robot.setdefault(r, []).append(k)
        for r, ids in sorted(by_robot.items()):
            self._seq += 1
            self.send_request(r, RequestMessage(r, self._seq, tuple(ids)).encode(), self._seq)
            self.requests_sent += 1
            self.keyframes_requested += len(ids)

    def _timer(self, q: Query):
        yield self.server.env.timeout(self.timeout_s)
        self.server.inbox.put(Timer(q))

    # -- answers and timers ---------------------------------------------------------------------
    def on_answer(self, msg: KeyframeMessage) -> bool:
        srv = self.server
        key = (msg.robot_id, msg.keyframe_id)
        kf = srv.state.keyframes.get(key)
        if kf is None or kf.bow is None:
            self.answers_unexpected += 1
            return False
        self.answers += 1
        if kf.full is None:
            kf.full = msg
        added = False
        for q in self._waiting.pop(key, []):
            q.needs.discard(key)
            if not q.needs and not q.done:
                added = self._resolve(q) or added
        if key not in self._own_waiting and not srv.budget.limited:
            added = self._match(kf, None) or added
        return added

    def expire(self, timer: Timer) -> bool:
        q = timer.query
        if q.done:
            return False
        self.queries_expired += 1
        for key in q.needs:
            waiting = self._waiting.get(key, [])
            if q in waiting:
                waiting.remove(q)
        return self._resolve(q)

    def _resolve(self, q: Query) -> bool:
        q.done = True
        self._own_waiting.discard(q.key)
        for pair in q.pairs:
            self._pending[pair] -= 1
        kf = self.server.state.keyframes[q.key]
        if kf.full is None:
            return False
        return self._match(kf, q)

    def _match(self, kf, q: Query | None) -> bool:
        """Verify a keyframe the server now holds in full against its candidates held (once):
        all of them, or under a budget only its query's requested ones."""
        key = (kf.robot, kf.kf_id)
        if key in self._matched:
            return False
        self._matched.add(key)
        srv = self.server
        candidates, norm = self._candidates[key]
        if srv.budget.limited:
            candidates = q.candidates
        asked = {k for k, _ in q.candidates} if q is not None else set()
        self.free_verifications += sum(
            1 for k, _ in candidates if k not in asked and srv.state.keyframes[k].full is not None)
        return srv.verify_candidates(kf, candidates, norm, charge=False)

    def stats(self) -> dict:
        return {"requests_sent": self.requests_sent,
                "keyframes_requested": self.keyframes_requested,
                "answers_received": self.answers, "answers_unexpected": self.answers_unexpected,
                "queries_expired": self.queries_expired,
                "free_verification_candidates": self.free_verifications,
                "candidates_skipped_pending": self.candidates_skipped_pending}
