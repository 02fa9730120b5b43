"""The compiled energies of the distance field: E of a population of poses read through a `DistanceField`.

`energies` is the squared kernel's, written so that LLVM vectorises its loop over the scan's points (the
field's speed is this loop's); `kernel_energies` puts the same distances through any other kernel's rho, point
by point. Both work in grid units: cells, the origin at the grid's corner.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slambench.search.field_layout import BLOCK_BITS, BLOCK_MASK, TILE_BITS, TILE_MASK
from slambench.search.rho import rho_at

_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}  # lets LLVM vectorise the sum; no nnan/ninf assumptions


@njit(nogil=True, cache=True)
def _candidate_d2(gx, gy, site_x, site_y, words, n_cols, tiles, pairs):  # pragma: no cover - compiled
    # The smaller squared distance (in cells^2) from grid point (gx, gy), inside the grid, to the two
    # candidates of its square. `energies` repeats these lines in its loop: called (even inlined by
    # numba) they keep LLVM from vectorising it.
    one = pairs.dtype.type(1)
    shift = pairs.dtype.type(pairs.itemsize * 4 - 1)
    low_mask = (one << shift) - one
    cell_bits = TILE_BITS + BLOCK_BITS
    ix = np.int64(gx)
    iy = np.int64(gy)
    block_word = words[(iy >> cell_bits) * n_cols + (ix >> cell_bits)]
    block_refined = np.int64(block_word & one)
    tile_at = (((iy >> TILE_BITS) & BLOCK_MASK) << BLOCK_BITS) + ((ix >> TILE_BITS) & BLOCK_MASK)
    tile_word = tiles[block_refined * (np.int64(block_word >> one) + tile_at)]
    tile_word = tile_word if block_refined == 1 else block_word
    tile_refined = np.int64(tile_word & one)
    cell_at = ((iy & TILE_MASK) << TILE_BITS) + (ix & TILE_MASK)
    pair = pairs[tile_refined * (np.int64(tile_word >> one) + cell_at)]
    pair = pair if tile_refined == 1 else tile_word >> one
    a = pair & low_mask
    b = pair >> shift
    return min((gx - site_x[a]) ** 2 + (gy - site_y[a]) ** 2, (gx - site_x[b]) ** 2 + (gy - site_y[b]) ** 2)


@njit(cache=True, nogil=True, fastmath=_FASTMATH)
def energies(
    poses, origin_x, origin_y, cell, scan_x, scan_y, reach, site_x, site_y, blocks, tiles, pairs, boundary
):  # pragma: no cover - compiled
    # E for each pose, computed in grid coordinates (cells, origin at the grid's corner: one
    # multiplication less per point, the scan and the sites are given in them). A pose
    # whose scan, a disc of radius `reach` around it, lies inside the grid with a cell to spare (every
    # pose inside the map's box) takes the fast loop: `_candidate_d2` written out, branch-free, with no
    # bounds to check, storing and counting nothing, so that LLVM vectorises and interleaves it with
    # gathers (a square that is not refined reads tiles[0] or pairs[0], always in cache, and keeps its
    # own word; named da and db matter too). Any other pose is `_energy_beyond`'s, point by point. A
    # pose with a non-finite value gets NaN.
    n_rows, n_cols = blocks.shape
    words = blocks.ravel()
    cell_bits = TILE_BITS + BLOCK_BITS
    one = pairs.dtype.type(1)
    shift = pairs.dtype.type(pairs.itemsize * 4 - 1)
    low_mask = (one << shift) - one
    safe = reach + 1.0
    out = np.empty(poses.shape[0])
    to_grid = 1.0 / cell
    for p in range(poses.shape[0]):
        x0 = (poses[p, 0] - origin_x) * to_grid
        y0 = (poses[p, 1] - origin_y) * to_grid
        cos_a = math.cos(poses[p, 2])
        sin_a = math.sin(poses[p, 2])
        inside = (
            (x0 >= safe) & (y0 >= safe) & (x0 <= (n_cols << cell_bits) - safe) & (y0 <= (n_rows << cell_bits) - safe)
        )
        if not (inside and np.isfinite(poses[p, 2])):
            finite = np.isfinite(x0) and np.isfinite(y0) and np.isfinite(poses[p, 2])
            if finite:
                total = _energy_beyond(
                    x0, y0, cos_a, sin_a, scan_x, scan_y, site_x, site_y, blocks, tiles, pairs, boundary
                )
                out[p] = total * cell * cell
            else:
                out[p] = np.nan
            continue
        total = 0.0
        for k in range(scan_x.shape[0]):
            gx = cos_a * scan_x[k] - sin_a * scan_y[k] + x0
            gy = sin_a * scan_x[k] + cos_a * scan_y[k] + y0
            ix = np.int64(gx)
            iy = np.int64(gy)
            block_word = words[(iy >> cell_bits) * n_cols + (ix >> cell_bits)]
            block_refined = np.int64(block_word & one)
            tile_at = (((iy >> TILE_BITS) & BLOCK_MASK) << BLOCK_BITS) + ((ix >> TILE_BITS) & BLOCK_MASK)
            tile_word = tiles[block_refined * (np.int64(block_word >> one) + tile_at)]
            tile_word = tile_word if block_refined == 1 else block_word
            tile_refined = np.int64(tile_word & one)
            cell_at = ((iy & TILE_MASK) << TILE_BITS) + (ix & TILE_MASK)
            pair = pairs[tile_refined * (np.int64(tile_word >> one) + cell_at)]
            pair = pair if tile_refined == 1 else tile_word >> one
            a = pair & low_mask
            b = pair >> shift
            da = (gx - site_x[a]) ** 2 + (gy - site_y[a]) ** 2
            db = (gx - site_x[b]) ** 2 + (gy - site_y[b]) ** 2
            total += min(da, db)
        out[p] = total * cell * cell
    return out


@njit(cache=True, nogil=True)
def _energy_beyond(
    x0, y0, cos_a, sin_a, scan_x, scan_y, site_x, site_y, blocks, tiles, pairs, boundary
):  # pragma: no cover - compiled
    # E of one pose whose scan may reach beyond the grid, point by point: a point beyond it gets an
    # exhaustive search over the boundary sites.
    n_rows, n_cols = blocks.shape
    words = blocks.ravel()
    limit_x = (n_cols << (TILE_BITS + BLOCK_BITS)) - 1e-6
    limit_y = (n_rows << (TILE_BITS + BLOCK_BITS)) - 1e-6
    total = 0.0
    for k in range(scan_x.shape[0]):
        gx = cos_a * scan_x[k] - sin_a * scan_y[k] + x0
        gy = sin_a * scan_x[k] + cos_a * scan_y[k] + y0
        if (gx < 0.0) | (gy < 0.0) | (gx > limit_x) | (gy > limit_y):
            nearest = np.inf
            for s in boundary:
                nearest = min(nearest, (gx - site_x[s]) ** 2 + (gy - site_y[s]) ** 2)
            total += nearest
        else:
            total += _candidate_d2(gx, gy, site_x, site_y, words, n_cols, tiles, pairs)
    return total


@njit(cache=True, nogil=True)
def kernel_energies(
    poses, origin_x, origin_y, cell, scan_x, scan_y, site_x, site_y, blocks, tiles, pairs, boundary, code, constants
):  # pragma: no cover - compiled
    # E under a kernel other than `squared`: the field's distance of each point (the one `energies` squares:
    # the nearer candidate inside the grid, the boundary sites beyond), in metres, through rho. Point by point,
    # not vectorised: `energies` stays the squared kernel's, to the bit.
    n_rows, n_cols = blocks.shape
    words = blocks.ravel()
    limit_x = (n_cols << (TILE_BITS + BLOCK_BITS)) - 1e-6
    limit_y = (n_rows << (TILE_BITS + BLOCK_BITS)) - 1e-6
    out = np.empty(poses.shape[0])
    to_grid = 1.0 / cell
    for p in range(poses.shape[0]):
        x0 = (poses[p, 0] - origin_x) * to_grid
        y0 = (poses[p, 1] - origin_y) * to_grid
        if not (np.isfinite(x0) and np.isfinite(y0) and np.isfinite(poses[p, 2])):
            out[p] = np.nan
            continue
        cos_a = math.cos(poses[p, 2])
        sin_a = math.sin(poses[p, 2])
        total = 0.0
        for k in range(scan_x.shape[0]):
            gx = cos_a * scan_x[k] - sin_a * scan_y[k] + x0
            gy = sin_a * scan_x[k] + cos_a * scan_y[k] + y0
            if (gx < 0.0) | (gy < 0.0) | (gx > limit_x) | (gy > limit_y):
                nearest = np.inf
                for s in boundary:
                    nearest = min(nearest, (gx - site_x[s]) ** 2 + (gy - site_y[s]) ** 2)
            else:
                nearest = _candidate_d2(gx, gy, site_x, site_y, words, n_cols, tiles, pairs)
            total += rho_at(math.sqrt(nearest) * cell, code, constants)
        out[p] = total
    return out
