"""bnb's node queue pops what a binary heap of (lower, upper, id) tuples pops, in the same order, batch by batch, ties
included (many nodes share a bound of 0 early in a search)."""

from __future__ import annotations

import heapq

import numpy as np
import pytest

from slambench.algorithms.bnb_queue import NodeQueue


@pytest.mark.parametrize("seed", range(5))
def test_batches_pop_as_a_heap_of_tuples_would(seed):
    rng = np.random.default_rng(seed)
    queue, heap = NodeQueue(capacity=4), []
    next_id = 0
    for _ in range(60):
        added = int(rng.integers(0, 50))
        lower = rng.choice([0.0, 0.5, 1.0, 2.0], added) if seed % 2 else rng.random(added)  # ties or none
        upper = rng.choice([1.0, 3.0], added)
        ids = np.arange(next_id, next_id + added)
        next_id += added
        queue.push(lower, upper, ids)
        for entry in zip(lower.tolist(), upper.tolist(), ids.tolist(), strict=True):
            heapq.heappush(heap, entry)
        assert len(queue) == len(heap)
        if heap:
            assert queue.first() == heap[0]
            assert queue.min_lower() == heap[0][0]
        count = int(rng.integers(1, 40))
        popped = queue.pop(count)
        expected = [heapq.heappop(heap) for _ in range(min(count, len(heap)))]
        assert list(zip(*(column.tolist() for column in popped), strict=True)) == expected
    rest = sorted(zip(*(column.tolist() for column in queue.take_all()), strict=True))
    assert rest == sorted(heap) and len(queue) == 0 and queue.min_lower() == float("inf")
