"""What each robot holds and what it sends a peer (pure bookkeeping, no SimPy).

Items (globals by their keyframe, loops by their verifier's sequence) are numbered 0, 1, 2 ...
per origin robot. A robot holds, per origin, a contiguous run 0 .. n-1 (its *summary vector*,
sent in hello beacons); an item that arrives ahead of a gap waits until the gap is filled, so
that every robot admits each origin's keyframes in order (the pose chain only grows forward).

Who sends what (epidemic exchange with a custodian rule, Vahdat & Becker's summary vectors):
robot ``i`` sends robot ``j`` (both in one component) the items of origin ``o`` that ``j``
lacks when ``o == i``, or when ``o`` is outside the component and ``i`` is the lowest robot of
the component holding more of ``o`` than ``j`` (so one copy, not one per neighbour).
"""

from __future__ import annotations


class Holdings:
    def __init__(self, n_origins: int):
        self.items: list[list] = [[] for _ in range(n_origins)]
        self._waiting: list[dict[int, object]] = [{} for _ in range(n_origins)]

    def counts(self) -> tuple[int, ...]:
        return tuple(len(x) for x in self.items)

    def has(self, origin: int, seq: int) -> bool:
        """Whether item ``seq`` of ``origin`` is held or waits for a gap to fill."""
        return seq < len(self.items[origin]) or seq in self._waiting[origin]

    def add(self, origin: int, seq: int, item) -> list[tuple[int, object]]:
        """Offer item ``seq`` of ``origin``; returns the items that became held, in order
        (none for a duplicate or an item ahead of a gap)."""
        if self.has(origin, seq):
            return []
        held = self.items[origin]
        self._waiting[origin][seq] = item
        out = []
        while len(held) in self._waiting[origin]:
            k = len(held)
            held.append(self._waiting[origin].pop(k))
            out.append((k, held[-1]))
        return out


def to_send(me: int, peer: int, origin: int, held: dict[int, tuple[int, ...]],
            component: tuple[int, ...]) -> bool:
    """Whether ``me`` is the one to send ``peer`` what it lacks of ``origin`` (see the module
    doc). ``held``: robot -> summary vector (``me``'s own included), of the robots heard."""
    if held[me][origin] <= held[peer][origin]:
        return False
    if origin == me:
        return True
    if origin in component:
        return False  # the origin sends its own
    need = held[peer][origin]
    custodians = [r for r in component if r in held and held[r][origin] > need and r != peer]
    return bool(custodians) and min(custodians) == me
