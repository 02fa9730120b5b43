"""Branch and bound's queue of nodes: (lower bound, centre's upper bound, id) triples, the smallest first, in arrays.

bnb pops a step's worth of nodes at once and files their children at once, so the queue works on batches: one
partition and one compaction per pop (linear in the queue), where a binary heap of tuples cost a Python call per
node (measured: bookkeeping was 12% of a median certificate on Killian's global instances). The order is the
heap's: by lower bound, ties by the centre's upper bound, then by id, so a run's nodes do not depend on how the
queue is kept.
"""

from __future__ import annotations

import numpy as np


class NodeQueue:
    """Nodes by (lower, upper, id), the smallest first; `pop(count)` removes the `count` smallest, in that order."""

    def __init__(self, capacity: int = 1024) -> None:
        self._lower = np.empty(capacity)
        self._upper = np.empty(capacity)
        self._ids = np.empty(capacity, dtype=np.int64)
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def push(self, lower: np.ndarray, upper: np.ndarray, ids: np.ndarray) -> None:
        added = len(lower)
        if self._count + added > len(self._lower):
            capacity = max(2 * len(self._lower), self._count + added)
            for name in ("_lower", "_upper", "_ids"):
                grown = np.empty(capacity, dtype=getattr(self, name).dtype)
                grown[: self._count] = getattr(self, name)[: self._count]
                setattr(self, name, grown)
        end = self._count + added
        self._lower[self._count : end] = lower
        self._upper[self._count : end] = upper
        self._ids[self._count : end] = ids
        self._count = end

    def pop(self, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The `count` smallest (all of them if fewer), removed, in order: (lower, upper, ids)."""
        n = self._count
        lower, upper, ids = self._lower[:n], self._upper[:n], self._ids[:n]
        if count >= n:
            chosen = np.arange(n)
        else:
            # the count-th smallest bound: every node below it, then the ties at it by (upper, id)
            kth = np.partition(lower, count - 1)[count - 1]
            below = np.flatnonzero(lower < kth)
            tied = np.flatnonzero(lower == kth)
            tied = tied[np.lexsort((ids[tied], upper[tied]))[: count - len(below)]]
            chosen = np.concatenate([below, tied])
        chosen = chosen[np.lexsort((ids[chosen], upper[chosen], lower[chosen]))]
        popped = lower[chosen].copy(), upper[chosen].copy(), ids[chosen].copy()
        keep = np.ones(n, dtype=bool)
        keep[chosen] = False
        left = n - len(chosen)
        self._lower[:left], self._upper[:left], self._ids[:left] = lower[keep], upper[keep], ids[keep]
        self._count = left
        return popped

    def take_all(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every node, removed (in no particular order)."""
        n = self._count
        self._count = 0
        return self._lower[:n].copy(), self._upper[:n].copy(), self._ids[:n].copy()

    def first(self) -> tuple[float, float, int]:
        """The smallest node, left in the queue."""
        n = self._count
        at = np.lexsort((self._ids[:n], self._upper[:n], self._lower[:n]))[0]
        return float(self._lower[at]), float(self._upper[at]), int(self._ids[at])

    def min_lower(self) -> float:
        """The smallest lower bound (+inf when empty)."""
        return float(self._lower[: self._count].min()) if self._count else float("inf")
