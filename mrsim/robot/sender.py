"""Send policies: what a robot does when its uplink is slower than its keyframe stream.

- ``fifo``: hand every message to the link at once; the link's own transmit queue (and its
  drop-tail limit) decides what survives. An unbounded link queue grows without limit.
- ``drop-oldest``: at most one message on the wire; up to ``max_backlog`` wait beside it and the
  oldest waiting one is dropped when a new one arrives.
- ``latest-only``: ``drop-oldest`` with a backlog of one: the newest keyframe replaces the waiting
  one (the default: a slow link stays useful, no unbounded backlog, and no capacity is spent on
  fragments the link would drop anyway, since a message is only handed over once the previous one
  has left the transmit queue).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mrsim.recorder import MessageRecord


@dataclass
class Outgoing:
    msg_id: int
    data: bytes
    record: MessageRecord
    meta: Any = None


class Sender:
    """Sits between a robot (or the server) and one Link."""

    def __init__(self, env, link, policy: str, max_backlog: int,
                 on_delivered: Callable[[Outgoing, float], None],
                 on_lost: Callable[[Outgoing], None] | None = None,
                 on_transmit: Callable[[Outgoing], None] | None = None,
                 on_left_queue: Callable[[Outgoing, float], None] | None = None):
        self.env = env
        self.link = link
        self.policy = policy
        self.max_backlog = 1 if policy == "latest-only" else max_backlog
        self.on_delivered = on_delivered
        self.on_lost = on_lost
        self.on_transmit = on_transmit
        self.on_left_queue = on_left_queue  # queue state a real sender sees (socket drained)
        self.backlog: deque[Outgoing] = deque()
        self.on_wire: Outgoing | None = None
        self.dropped_by_sender = 0

    def offer(self, item: Outgoing) -> None:
        if self.policy == "fifo":
            self._transmit(item)
            return
        if self.on_wire is None:
            self._transmit(item)
            return
        self.backlog.append(item)
        while len(self.backlog) > self.max_backlog:
            old = self.backlog.popleft()
            old.record.outcome = "dropped-by-sender"
            self.dropped_by_sender += 1

    def _transmit(self, item: Outgoing) -> None:
        item.record.t_sent_s = self.env.now
        item.record.outcome = "in-flight"
        if self.on_transmit is not None:
            self.on_transmit(item)
        delivered_ev, left_queue_ev = self.link.send_message(item.msg_id, len(item.data), item)
        delivered_ev.callbacks.append(lambda ev, it=item: self._finished(it, ev.value))
        if self.on_left_queue is not None:
            left_queue_ev.callbacks.append(
                lambda ev, it=item: self.on_left_queue(it, self.env.now))
        if self.policy != "fifo":
            self.on_wire = item
            left_queue_ev.callbacks.append(lambda ev, it=item: self._left_queue(it))

    def _left_queue(self, item: Outgoing) -> None:
        if self.on_wire is item:
            self.on_wire = None
            if self.backlog:
                self._transmit(self.backlog.popleft())

    def _finished(self, item: Outgoing, delivery) -> None:
        item.record.t_resolved_s = delivery.t_event_s
        if delivery.delivered:
            item.record.t_delivered_s = delivery.t_delivered_s
            item.record.outcome = "delivered"
            self.on_delivered(item, delivery.t_delivered_s)
        else:
            item.record.outcome = "lost"
            if self.on_lost is not None:
                self.on_lost(item)
