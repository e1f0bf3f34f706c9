"""A robot's own server: the central server's algorithms run on what this robot has received.

:class:`PeerServer` is :class:`mrsim.server.process.Server` (place recognition on its BoW
database, PnP verification, the gtsam pose graph with PCM, the two-stage requests) with one
rule added: which keyframe pairs this robot verifies. Every pair is verified once in the team:
an intra-robot pair by its robot, an inter-robot pair by the lower robot id (the owner of the
other keyframe answers its request with the full keyframe).
"""

from __future__ import annotations

from mrsim.server.bow import BowDatabase
from mrsim.server.process import Server


class PeerDatabase(BowDatabase):
    """A BoW database whose queries can be restricted (``allow``: key -> bool, or False for
    no candidates at all, or None for every entry)."""

    allow = None

    def query(self, bow, top_k, *, exclude=None, min_score=0.0):
        allow = self.allow
        if allow is False:
            return []
        if allow is not None:
            inner = exclude

            def exclude(key, inner=inner):  # noqa: E306
                return not allow(key) or (inner is not None and inner(key))
        return super().query(bow, top_k, exclude=exclude, min_score=min_score)


def pair_rule(me: int, query_robot: int):
    """Which database entries robot ``me`` may pair with a keyframe of ``query_robot``."""
    if query_robot == me:
        return lambda key: key[0] >= me  # its own, and robots above it
    if query_robot > me:
        return lambda key: key[0] == me  # that robot's keyframe against its own
    return False  # the lower robot verifies this pair


class PeerServer(Server):
    def __init__(self, me: int, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.me = me
        self.db = PeerDatabase()

    def admit(self, msg, bow, full):
        self.db.allow = pair_rule(self.me, msg.robot_id)
        try:
            return super().admit(msg, bow, full)
        finally:
            self.db.allow = None

    def knows(self, robot: int, kf_id: int) -> bool:
        return (robot, kf_id) in self.state.keyframes
