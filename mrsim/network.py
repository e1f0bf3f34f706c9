"""The scenario's links, built from netmodels: one uplink and one downlink per robot, or all
uplinks on one shared medium (one WiFi cell / one server ingress)."""

from __future__ import annotations

import numpy as np

from mrsim.errors import ConfigError


class LinkFactory:
    def __init__(self, env, sc, medium_rng: np.random.Generator):
        self.env = env
        self.sc = sc
        self.medium = None
        if sc.network.medium == "shared":
            for i, r in enumerate(sc.robots):
                if r.uplink is not None:
                    raise ConfigError(f"robots[{i}].uplink: per-robot uplinks are not allowed with "
                                      f"network.medium: shared (the medium has one spec)")
            from netmodels import SharedMedium, parse_link
            from netmodels.plugins import is_plugin_spec

            if is_plugin_spec(sc.network.uplink):
                raise ConfigError("network.uplink: a link plugin (plugin:...) models one link; "
                                  "not allowed with network.medium: shared")
            if parse_link(sc.network.uplink).has_contacts:
                raise ConfigError("network.uplink: contact windows (contact=, rendezvous=) are "
                                  "per link; not allowed with network.medium: shared")

            self.medium = SharedMedium(env, sc.network.uplink, medium_rng,
                                       scheduling=sc.network.scheduling)

    def uplink(self, robot, rng: np.random.Generator):
        from netmodels.plugins import make_link  # a netmodels Link, or a plugin's (issue 17)

        if self.medium is not None:
            return self.medium.link(robot.name)
        return make_link(self.env, robot_spec(self.sc.robot_uplink(robot), robot.name), rng,
                         f"{robot.name}/up")

    def downlink(self, robot, rng: np.random.Generator):
        from netmodels.plugins import make_link

        return make_link(self.env, robot_spec(self.sc.robot_downlink(robot), robot.name), rng,
                         f"{robot.name}/down")


    def uplink_streams(self, robot, rng: np.random.Generator):
        """Two-stage exchange: ``(uplink, global_link, answer_link)``. On a per-robot uplink the
        two streams get their own queues, served a packet at a time in turn (a netmodels
        round-robin medium of the robot's uplink spec), so a global never waits behind a whole
        keyframe answer; on a shared medium both use the robot's one link."""
        if self.medium is not None:
            link = self.medium.link(robot.name)
            return link, link, link
        from netmodels import SharedMedium
        from netmodels.plugins import is_plugin_spec

        if is_plugin_spec(self.sc.robot_uplink(robot)):  # one plugin link carries both streams
            link = self.uplink(robot, rng)
            return link, link, link

        medium = SharedMedium(self.env, robot_spec(self.sc.robot_uplink(robot), robot.name), rng,
                              scheduling="round-robin", name=f"{robot.name}/up")
        return MediumUplink(medium), medium.link("global"), medium.link("answer")


class MediumUplink:
    """A robot's round-robin uplink seen as one link (``stats``, ``queue_bytes``)."""

    def __init__(self, medium, streams=("global", "answer")):
        self.medium = medium
        self.streams = [medium.link(name) for name in streams]

    @property
    def stats(self):
        return self.medium.stats

    @property
    def queue_bytes(self) -> int:
        return sum(link.queue_bytes for link in self.streams)


def robot_spec(text: str, robot: str):
    """The link spec of one robot: a ``rendezvous=FILE`` term reads that robot's windows."""
    from netmodels import parse_link

    return parse_link(text).for_node(robot)


def sample_queues(env, names, uplinks, downlinks, samples: list, period_s: float = 0.5):
    """SimPy process: every ``period_s``, the backlog of every link (for link_timeline.csv)."""
    while True:
        t = env.now
        for name, up, down in zip(names, uplinks, downlinks):
            samples.append((name, "up", t, up.queue_bytes))
            samples.append((name, "down", t, down.queue_bytes))
        yield env.timeout(period_s)


def link_timeline(samples: list, messages) -> list:
    """Backlog samples joined with cumulative offered / delivered / dropped payload bytes, from
    the message records: offered when a message is made, delivered when it arrives, dropped (by
    the send policy, the queue or the channel) from the moment it was made or sent."""
    from mrsim.recorder import LinkSample

    from mrsim.recorder import UPLINK_KINDS

    by_link: dict[tuple[str, str], list] = {}
    for m in messages:
        d = "up" if m.kind in UPLINK_KINDS else "down"
        by_link.setdefault((m.robot, d), []).append(m)
    cols = {}
    for key, ms in by_link.items():
        offered = np.array([m.t_made_s for m in ms])  # what the robot (or server) produced
        size = np.array([m.size_bytes for m in ms], dtype=np.int64)
        deliv = np.array([m.t_delivered_s if m.outcome == "delivered" else np.inf for m in ms])
        # a dropped or lost message counts as dropped from the moment it was sent (or made)
        gone = np.array([(m.t_sent_s if m.t_sent_s is not None else m.t_made_s)
                         if m.outcome in ("lost", "dropped-by-sender") else np.inf for m in ms])
        cols[key] = tuple(_cumulative(t, size) for t in (offered, deliv, gone))
    out = []
    empty = (np.zeros(0), np.zeros(0, dtype=np.int64))
    for name, direction, t, q in samples:
        c = cols.get((name, direction), (empty, empty, empty))
        vals = [int(cs[np.searchsorted(ts, t, side="right") - 1]) if len(ts) and ts[0] <= t else 0
                for ts, cs in c]
        out.append(LinkSample(name, direction, t, int(q), *vals))
    return out


def _cumulative(t: np.ndarray, size: np.ndarray):
    order = np.argsort(t, kind="stable")
    t, size = t[order], size[order]
    keep = np.isfinite(t)
    return t[keep], np.cumsum(size[keep])
