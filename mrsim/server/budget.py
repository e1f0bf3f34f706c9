"""Loop-closure budget (Swarm-SLAM style): at most N candidate verifications per period per
robot pair (``server.verify_budget`` over a sliding ``server.verify_budget_period_s``)."""

from __future__ import annotations

from collections import deque


class VerifyBudget:
    def __init__(self, per_period: int, period_s: float):
        self.per_period = int(per_period)
        self.period_s = float(period_s)
        self._spent: dict[tuple[int, int], deque] = {}
        self.refused = 0  # candidates left unverified (or unrequested) by the budget

    @property
    def limited(self) -> bool:
        return self.per_period > 0

    def take(self, robot_a: int, robot_b: int, t_s: float) -> bool:
        """Spend one verification of the pair (either order) at ``t_s``; False when the pair
        has spent its budget within the last period."""
        if not self.limited:
            return True
        times = self._spent.setdefault((min(robot_a, robot_b), max(robot_a, robot_b)), deque())
        while times and times[0] <= t_s - self.period_s:
            times.popleft()
        if len(times) >= self.per_period:
            self.refused += 1
            return False
        times.append(t_s)
        return True
