"""The adaptive sender's controller (``exchange.strategy: adaptive``); pure arithmetic.

What it knows is what a real sender knows, never the link's configured rate:

- *queue state*: when each of its messages has left the transmit queue (the socket buffer
  drained). A message handed over at ``t_handed`` starts transmitting at ``max(t_handed,
  t_previous_left)``; its size over the time until it left is one throughput sample (payload
  bit/s). The estimate is an EWMA of the samples (``alpha``). A link that serialises nothing
  (unlimited) gives infinite samples: the estimate stays "no limit seen";
- *delivery feedback*: the creation-to-delivery latency of messages acknowledged so far (EWMA).
  The acknowledgement is taken to reach the robot at the delivery instant (the downlink's own
  latency is not modelled for it).

At each keyframe :meth:`AdaptiveController.plan` picks a fraction ``f`` of the features (window
and extra corners alike, the strongest first) so that the keyframe alone leaves the link within
the latency target, with ``HEADROOM`` to spare, scaled down further while the measured latency
exceeds the target; ``f`` never goes below ``min_fraction``. If the bytes already waiting plus
this keyframe would take longer than the target to leave, the keyframe is skipped (the keyframe
rate drops): only its odometry pose is sent. With nothing waiting, a keyframe always goes (at
``min_fraction`` if need be), even when it alone cannot leave within the target: an idle link
is the lowest latency the sender can have, and skipping then would stop the sends, and with
them every new throughput sample, for good (on a link too slow for the smallest keyframe).
Features are kept before keyframes (a keyframe with too few features fails geometric
verification; a skipped one costs only place-recognition chances), so the features shrink only
when one keyframe per target interval does not fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

HEADROOM = 0.8  # plan for 80 % of the estimated throughput


@dataclass(frozen=True)
class Plan:
    fraction: float  # of the features to send (1: all)
    send: bool  # False: skip the keyframe, send its pose alone
    rate_bps: float | None  # the estimate the decision used (None: nothing measured yet)


class AdaptiveController:
    def __init__(self, latency_target_s: float, min_fraction: float, alpha: float = 0.3):
        self.target_s = float(latency_target_s)
        self.min_fraction = float(min_fraction)
        self.alpha = float(alpha)
        self.rate_bps: float | None = None  # None: no sample yet; inf: no limit seen
        self.latency_s: float | None = None
        self._free_at = -math.inf
        self._last_kf_t: float | None = None
        self.interval_s: float | None = None

    # -- feedback -------------------------------------------------------------------------------
    def on_left_queue(self, size_bytes: int, t_handed_s: float, t_left_s: float) -> None:
        start = max(t_handed_s, self._free_at)
        self._free_at = t_left_s
        dt = t_left_s - start
        sample = math.inf if dt <= 1e-9 else size_bytes * 8 / dt
        self.rate_bps = sample if self.rate_bps is None else _ewma(self.rate_bps, sample,
                                                                    self.alpha)

    def on_delivered(self, latency_s: float) -> None:
        self.latency_s = latency_s if self.latency_s is None else _ewma(self.latency_s, latency_s,
                                                                         self.alpha)

    # -- decision -------------------------------------------------------------------------------
    def plan(self, t_s: float, full_bytes: int, fixed_bytes: int, waiting_bytes: int) -> Plan:
        """``full_bytes``: the keyframe with every feature; ``fixed_bytes``: its part that does
        not shrink with the features (header, CRC); ``waiting_bytes``: what the sender has not
        yet got out of its transmit queue."""
        if self._last_kf_t is not None:
            dt = t_s - self._last_kf_t
            self.interval_s = dt if self.interval_s is None else _ewma(self.interval_s, dt,
                                                                        self.alpha)
        self._last_kf_t = t_s
        rate = self.rate_bps
        if rate is None or math.isinf(rate) or self.interval_s is None:
            return Plan(1.0, True, rate)
        budget = rate / 8 * self.target_s * HEADROOM
        if self.latency_s is not None and self.latency_s > self.target_s:
            budget *= self.target_s / self.latency_s
        variable = max(full_bytes - fixed_bytes, 1)
        f = min(1.0, max(self.min_fraction, (budget - fixed_bytes) / variable))
        size = fixed_bytes + f * variable
        send = waiting_bytes <= 0 or (waiting_bytes + size) * 8 / rate <= self.target_s
        return Plan(f, send, rate)


def _ewma(old: float, new: float, alpha: float) -> float:
    if math.isinf(new) or math.isinf(old):
        return new
    return (1 - alpha) * old + alpha * new
