"""Candidate lists of squares of cells: per block of 2 x 2 or 3 x 3 cells, the map points that can be the nearest of
some position in it, each once.

A cell's list (slambench.search.bound_grids) holds the nearest map point of every position in the cell, so the union
of a block's cell lists holds it for every position in the block. The union repeats the wall samples that face
several of its cells and keeps points that are nobody's nearest in the block: a candidate that another is strictly
nearer to at all four corners of the block is nearer over all of it (|w - a|^2 - |w - q|^2 is linear in w, the
block is convex) and is dropped, as in the cells' own lists. On Killian's map (5 cm cells) the union of a block's
cell lists holds 6.1 and 13.7 entries for 2 and 3 cells a side, its list 2.2 and 2.9: bnb's coupled bound reads one
list per scan point whose reach box lies in a block, in place of every cell the box overlaps (about a quarter less
CPU per node, the same bound). They take 5.9 of the bound grids' 15.6 MiB on Killian's map (blocks of 4 cells a side
took 3.7 more and gained nothing measurable).

Stored in CSR: `offsets` (len(BLOCK_SIZES), cells + 1) int32, row k for blocks of BLOCK_SIZES[k] cells, indexed by
the block's lower-left cell, into one int32 `candidates` array (row k + 1 starts where row k ends). A block that
reaches beyond the area, or holds a cell with no list, has an empty list: its positions have no list to read.
"""

from __future__ import annotations

import numpy as np
from numba import njit

BLOCK_SIZES = (2, 3)  # cells a side; a reach box of up to 3 cells a side reads one list (4 and 5: no gain)


@njit(cache=True, nogil=True)
def undominated(offsets, candidates, map_x, map_y, ox, oy, cell, nx, size):  # pragma: no cover - compiled
    """Per list entry, False where another entry of the same list is strictly nearer at all four corners of the
    square of `size` cells whose lower-left cell owns the list."""
    keep = np.ones(candidates.shape[0], dtype=np.bool_)
    corner_x = np.empty(4)
    corner_y = np.empty(4)
    side = cell * size
    for at in range(offsets.shape[0] - 1):
        if offsets[at + 1] - offsets[at] < 2:
            continue
        x0 = ox + cell * (at % nx)
        y0 = oy + cell * (at // nx)
        corner_x[0], corner_x[1], corner_x[2], corner_x[3] = x0, x0 + side, x0, x0 + side
        corner_y[0], corner_y[1], corner_y[2], corner_y[3] = y0, y0, y0 + side, y0 + side
        for s in range(offsets[at], offsets[at + 1]):
            q = candidates[s]
            for t in range(offsets[at], offsets[at + 1]):
                a = candidates[t]
                if a == q:
                    continue
                nearer = True
                for c in range(4):
                    to_a = (corner_x[c] - map_x[a]) ** 2 + (corner_y[c] - map_y[a]) ** 2
                    to_q = (corner_x[c] - map_x[q]) ** 2 + (corner_y[c] - map_y[q]) ** 2
                    if to_a >= to_q:
                        nearer = False
                        break
                if nearer:
                    keep[s] = False
                    break
    return keep


def kept(offsets: np.ndarray, candidates: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CSR lists with only the entries `keep` marks (offsets int32)."""
    kept_before = np.zeros(len(candidates) + 1, dtype=np.int64)  # kept entries before each index
    np.cumsum(keep, out=kept_before[1:])
    return kept_before[offsets].astype(np.int32), np.ascontiguousarray(candidates[keep])


@njit(cache=True, nogil=True)
def _union_pass(offsets, candidates, nx, ny, size, block_offsets, out):  # pragma: no cover - compiled
    # Counts (block_offsets empty) or fills each block's union of its cells' lists, each point once; shared so
    # that both passes agree. A block beyond the area or with a cell without a list gets none.
    counts = np.zeros(nx * ny, dtype=np.int64)
    fill = block_offsets.shape[0] > 0
    for j in range(ny - size + 1):
        for i in range(nx - size + 1):
            block = j * nx + i
            complete = True
            for jj in range(j, j + size):
                for ii in range(i, i + size):
                    if offsets[jj * nx + ii + 1] <= offsets[jj * nx + ii]:
                        complete = False
            if not complete:
                continue
            first = block_offsets[block] if fill else 0
            n = 0
            for jj in range(j, j + size):
                for ii in range(i, i + size):
                    at = jj * nx + ii
                    for s in range(offsets[at], offsets[at + 1]):
                        p = candidates[s]
                        seen = False
                        if fill:
                            for t in range(first, first + n):
                                if out[t] == p:
                                    seen = True
                                    break
                        if not seen:
                            if fill:
                                out[first + n] = p
                            n += 1
            counts[block] = n
    return counts


def _union(offsets: np.ndarray, candidates: np.ndarray, nx: int, ny: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Each block's union of its cells' lists, each point once (the count pass counts repeats: an upper bound)."""
    counts = _union_pass(offsets, candidates, nx, ny, size, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int32))
    starts = np.zeros(nx * ny + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    buffer = np.full(int(starts[-1]), -1, dtype=np.int32)
    filled = _union_pass(offsets, candidates, nx, ny, size, starts, buffer)
    used = np.zeros(len(buffer), dtype=bool)
    used[np.repeat(starts[:-1], filled) + _ranks(filled)] = True
    return kept(starts, buffer, used)


def _ranks(counts: np.ndarray) -> np.ndarray:
    """0, 1, ..., c - 1 for each count c, concatenated."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    return np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)


def block_lists(
    offsets: np.ndarray, candidates: np.ndarray, map_points: np.ndarray, origin: np.ndarray, cell: float, shape
) -> tuple[np.ndarray, np.ndarray]:
    """The blocks' lists of every size in BLOCK_SIZES from the cells' (`offsets`, `candidates`) of a grid of `shape`
    (ny, nx) cells at `origin`: (offsets, candidates), as the module docstring says."""
    ny, nx = shape
    map_x = np.ascontiguousarray(map_points[:, 0])
    map_y = np.ascontiguousarray(map_points[:, 1])
    rows, lists = [], []
    base = 0
    for size in BLOCK_SIZES:
        union_offsets, union = _union(offsets, candidates, nx, ny, size)
        keep = undominated(union_offsets, union, map_x, map_y, origin[0], origin[1], cell, nx, size)
        block_offsets, block = kept(union_offsets, union, keep)
        rows.append(block_offsets.astype(np.int64) + base)
        lists.append(block)
        base += len(block)
    if base >= 2**31:
        raise ValueError("too many block candidates for int32 offsets: use a larger cell")
    return np.ascontiguousarray(np.vstack(rows).astype(np.int32)), np.ascontiguousarray(np.concatenate(lists))
