"""The fast backend of E: a precomputed field of nearest-map-point candidates.

What is stored, and why (the numbers are in the report of issue 2; `bench/objective.py` prints them):
- Interpolating a distance (or squared distance) field is inexact exactly where E matters: near the
  walls, where residuals are a few centimetres, the field has a cone at every map point and a ridge
  between neighbours. Instead every cell stores two map-point indices, the candidates, and a lookup
  computes the exact squared distance to both and keeps the smaller. Wherever the true nearest map point
  is a candidate, the value is exact; elsewhere it is the distance to a point a little farther away.
- The candidates of a square are chosen among the nearest map points of a few samples in it, as the pair
  with the smallest worst error at its samples. Along a straight wall sampled more densely than the map
  points, a cell meets at most two Voronoi regions, so the pair is exact there.
- Three levels: the area (the map's bounding box grown by the scan's reach, so that every scan point of
  a pose inside the map falls in it) is cut into blocks of BLOCK x BLOCK tiles of TILE x TILE fine cells.
  A block or a tile is one square with one pair when that pair matches the exact value within
  COARSE_TOLERANCE (relative) at its samples; otherwise it is refined into its tiles, or its fine cells.
  Far from the map whole blocks are one pair, so the wide ring that only the scan's reach needs costs
  almost nothing, and the field is small enough to live in the processor's caches, which is what
  decides the speed of the gathers at random poses (issue 2: the rest of the time is the arithmetic).
- A square that is one pair stores the pair itself in its parent's word (flag bit 0), a refined one the
  offset of its children (flag bit 1): one dependent gather per level, no table of coarse pairs.
- Beyond the area (poses outside the map), the nearest map point is the nearest map point of the point
  where the segment to it crosses the area's boundary; the field keeps the nearest map points of a dense
  sampling of that boundary and those points are searched exhaustively (exact up to the sampling step).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from filelock import FileLock
from numba import njit
from scipy.spatial import cKDTree

from slambench.search.kernels import SQUARED_KERNEL, Kernel, rho_at
from slambench.search.objective import Objective
from slambench.store import cache

FIELD_VERSION = 2
TILE_BITS = 3
TILE = 1 << TILE_BITS  # fine cells per tile side; powers of two, so the kernel finds the squares with shifts
TILE_MASK = TILE - 1
BLOCK_BITS = 3
BLOCK = 1 << BLOCK_BITS  # tiles per block side
BLOCK_MASK = BLOCK - 1
CHILDREN = TILE * TILE  # == BLOCK * BLOCK: the children of a refined block or tile
COARSE_TOLERANCE = 0.005  # a block or tile is one pair when the pair is this close (relative) at its samples
SPACING_FACTOR = 0.75  # the fine cell is this fraction of the map points' median spacing...
FINE_CELL_LIMITS = (0.01, 0.05)  # ...within these limits (metres)
REACH_MARGIN = 1.0  # metres beyond the scan's reach covered by the field
MAX_FIELD_BYTES = 256 * 2**20
_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}  # lets LLVM vectorise the sum; no nnan/ninf assumptions
assert TILE == BLOCK  # one child count for both refined levels


@dataclass(frozen=True)
class DistanceField:
    """Nearest-map-point candidates over a grid of blocks, in a frame whose origin is `origin`.

    All three arrays hold words of one unsigned type (`word_dtype`). A pair packs two site indices,
    a | b << pair_shift. A word of `blocks` or `tiles` is pair << 1 (the whole square is that pair) or
    offset << 1 | 1 (refined): block (I, J) = blocks[J, I] refined has its tile (i, j) at
    tiles[offset + j * BLOCK + i]; a tile refined has its cell (i, j)'s pair at pairs[offset + j * TILE + i].
    sites: map points relative to `origin`; boundary_sites: indices of the sites searched for points
    beyond the grid.
    """

    origin: np.ndarray
    cell: float
    blocks: np.ndarray
    tiles: np.ndarray
    pairs: np.ndarray
    sites: np.ndarray
    boundary_sites: np.ndarray

    @property
    def tile_size(self) -> float:
        return self.cell * TILE

    @property
    def block_size(self) -> float:
        return self.cell * TILE * BLOCK

    @property
    def nbytes(self) -> int:
        return sum(getattr(self, f.name).nbytes for f in fields(self) if isinstance(getattr(self, f.name), np.ndarray))

    @property
    def refined_blocks(self) -> int:
        return int(np.count_nonzero(self.blocks & 1))

    @property
    def fine_tiles(self) -> int:
        return int(np.count_nonzero(self.tiles & 1))

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "version": np.array(FIELD_VERSION),
            "origin": self.origin,
            "cell": np.array(self.cell),
            "tile": np.array(TILE),
            "block": np.array(BLOCK),
            "blocks": self.blocks,
            "tiles": self.tiles,
            "pairs": self.pairs,
            "sites": self.sites,
            "boundary_sites": self.boundary_sites,
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], map_points: np.ndarray) -> DistanceField | None:
        """The field saved by `arrays()`, or None unless it is complete and consistent with `map_points`.

        The kernels do not check bounds, so every index is checked here, once.
        """
        try:
            if int(arrays["version"]) != FIELD_VERSION or int(arrays["tile"]) != TILE or int(arrays["block"]) != BLOCK:
                return None
            origin = np.asarray(arrays["origin"], dtype=float)
            cell = float(arrays["cell"])
            blocks, tiles, pairs = arrays["blocks"], arrays["tiles"], arrays["pairs"]
            sites, boundary = arrays["sites"], arrays["boundary_sites"]
        except (KeyError, TypeError, ValueError):
            return None
        if origin.shape != (2,) or not (np.isfinite(cell) and cell > 0):
            return None
        if sites.shape != map_points.shape or not np.allclose(sites + origin, map_points, rtol=0.0, atol=1e-9):
            return None
        dtype = word_dtype(len(sites))
        if blocks.ndim != 2 or blocks.size == 0 or tiles.ndim != 1 or pairs.ndim != 1:
            return None
        if any(words.dtype != dtype or words.size == 0 for words in (blocks, tiles, pairs)):
            return None
        if boundary.dtype != np.int64 or boundary.size == 0 or boundary.min() < 0 or boundary.max() >= len(sites):
            return None
        if not (
            _words_in_range(blocks.ravel(), len(tiles), len(sites)) and _words_in_range(tiles, len(pairs), len(sites))
        ):
            return None
        if unpack_pairs(pairs).max() >= len(sites):
            return None
        return cls(origin, cell, blocks, tiles, pairs, sites, boundary)


def _words_in_range(words: np.ndarray, n_children: int, n_sites: int) -> bool:
    refined = (words & 1).astype(bool)
    offsets = (words[refined] >> words.dtype.type(1)).astype(np.int64)
    if offsets.size and offsets.max() + CHILDREN > n_children:
        return False
    inline = unpack_pairs(words[~refined] >> words.dtype.type(1))
    return inline.size == 0 or inline.max() < n_sites


def field_for(map_points: np.ndarray, reach: float) -> tuple[DistanceField, bool]:
    """The field of a map for scans reaching `reach` metres, and whether it came from the disk cache.

    Built once per (map, reach rounded up to a metre, build parameters) and cached by content hash; a file
    that cannot be read or does not match is rebuilt. A lock makes concurrent processes build it once.
    Within a process the field is also kept by that key while its file is unchanged, so the many
    instances of a suite that share one map (the artificial scene's) share one field in memory.
    """
    map_points = np.ascontiguousarray(map_points, dtype=float)
    reach = float(math.ceil(max(reach, 0.0)))
    parameters = (FIELD_VERSION, TILE, BLOCK, COARSE_TOLERANCE, SPACING_FACTOR, FINE_CELL_LIMITS, REACH_MARGIN, reach)
    key = cache.content_hash("distance-field", repr(parameters), map_points)
    path = cache.cache_dir() / f"field-{key}.npz"
    kept = _IN_MEMORY.get(str(path))
    if kept is not None and kept[0] == _stamp(path):
        return kept[1], True
    field, loaded = _load_or_build(path, map_points, reach)
    if len(_IN_MEMORY) >= IN_MEMORY_FIELDS:
        _IN_MEMORY.pop(next(iter(_IN_MEMORY)))
    _IN_MEMORY[str(path)] = (_stamp(path), field)
    return field, loaded


IN_MEMORY_FIELDS = 256
_IN_MEMORY: dict[str, tuple[tuple[int, int] | None, DistanceField]] = {}


def _stamp(path: Path) -> tuple[int, int] | None:
    try:
        status = path.stat()
    except OSError:
        return None
    return status.st_mtime_ns, status.st_size


def _load_or_build(path: Path, map_points: np.ndarray, reach: float) -> tuple[DistanceField, bool]:
    with FileLock(str(path) + ".lock"):
        arrays = cache.load_arrays(path)
        field = None if arrays is None else DistanceField.from_arrays(arrays, map_points)
        if field is not None:
            return field, True
        field = build_field(map_points, reach)
        cache.save_arrays_atomically(path, **field.arrays())
        return field, False


def build_field(map_points: np.ndarray, reach: float) -> DistanceField:
    """Build the field of `map_points` covering their bounding box grown by `reach` + REACH_MARGIN."""
    map_points = np.ascontiguousarray(map_points, dtype=float)
    if map_points.ndim != 2 or map_points.shape[1] != 2 or len(map_points) == 0:
        raise ValueError("a distance field needs a non-empty (m, 2) array of map points")
    tree = cKDTree(map_points)
    cell = fine_cell_size(map_points, tree)
    while True:
        field = _build_at(map_points, tree, cell, reach)
        if field.nbytes <= MAX_FIELD_BYTES:
            return field
        cell *= 1.5  # only for maps far larger than the paper's: trade accuracy for the memory bound


def fine_cell_size(map_points: np.ndarray, tree: cKDTree) -> float:
    """SPACING_FACTOR times the median spacing of the map points, within FINE_CELL_LIMITS."""
    if len(map_points) < 2:
        return FINE_CELL_LIMITS[1]
    spacing, _ = tree.query(map_points, k=2, workers=-1)
    return float(np.clip(SPACING_FACTOR * np.median(spacing[:, 1]), *FINE_CELL_LIMITS))


def _build_at(map_points: np.ndarray, tree: cKDTree, cell: float, reach: float) -> DistanceField:
    tile, block = cell * TILE, cell * TILE * BLOCK
    pad = reach + REACH_MARGIN
    origin = map_points.min(axis=0) - pad
    extent = map_points.max(axis=0) + pad - origin
    n_blocks_x, n_blocks_y = (int(v) for v in np.ceil(extent / block).astype(int))
    sites = map_points - origin
    dtype = word_dtype(len(sites))
    floor = cell * cell

    # Blocks: each sampled at its tiles' corners; the candidates are the nearest points of its corners,
    # edge midpoints and centre. Only the blocks that fail are sampled at the finer levels, so the wide
    # ring far from the map is never sampled finely (most of the build time is these tree queries).
    block_corners = _grid_points(block * np.arange(n_blocks_x), block * np.arange(n_blocks_y))
    block_pairs, block_error = _square_pairs(tree, origin, sites, block_corners, tile, BLOCK, floor)
    refined = np.flatnonzero(block_error > COARSE_TOLERANCE)

    # Tiles of the refined blocks, row-major in their block, blocks in order; each sampled at a 3 x 3 lattice.
    tile_offsets = tile * np.column_stack([np.tile(np.arange(BLOCK), BLOCK), np.repeat(np.arange(BLOCK), BLOCK)])
    tile_corners = (block_corners[refined, None, :] + tile_offsets[None]).reshape(-1, 2)
    tile_pairs, tile_error = _square_pairs(tree, origin, sites, tile_corners, tile / 2, 2, floor)
    fine = tile_error > COARSE_TOLERANCE
    fine_tiles = np.flatnonzero(fine)
    fine_pairs = _fine_pairs(tree, origin, sites, tile_corners[fine_tiles], cell)

    block_words = _pack(block_pairs, dtype) << dtype(1)
    block_words[refined] = _refined_words(len(refined), dtype)
    tile_words = _pack(tile_pairs, dtype) << dtype(1)
    tile_words[fine_tiles] = _refined_words(len(fine_tiles), dtype)
    # The kernel reads tiles[0] and pairs[0] for squares that are not refined: both must exist.
    tile_words = tile_words if tile_words.size else np.zeros(1, dtype)
    pairs = _pack(fine_pairs, dtype) if len(fine_pairs) else np.zeros(1, dtype)
    boundary = _boundary_sites(tree, origin, n_blocks_x * block, n_blocks_y * block, step=tile / 4)
    return DistanceField(origin, cell, block_words.reshape(n_blocks_y, n_blocks_x), tile_words, pairs, sites, boundary)


def _refined_words(count: int, dtype: type) -> np.ndarray:
    offsets = CHILDREN * np.arange(count, dtype=np.int64)
    if count and offsets[-1] >= 2 ** (8 * np.dtype(dtype).itemsize - 1):
        raise ValueError("distance field too large for its word type")
    return (offsets.astype(dtype) << dtype(1)) | dtype(1)


def _square_pairs(
    tree: cKDTree, origin: np.ndarray, sites: np.ndarray, corners: np.ndarray, step: float, steps: int, floor: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pair and its worst error of each square of side step * steps with lower-left corner in `corners`.

    The error is measured at the square's (steps + 1)^2 lattice of spacing `step`; the candidates are the
    nearest points of its 3 x 3 lattice of corners, edge midpoints and centre (steps is even).
    """
    lattice = _grid_points(step * np.arange(steps + 1), step * np.arange(steps + 1))
    samples = corners[:, None, :] + lattice[None]
    distance, nearest = tree.query(samples.reshape(-1, 2) + origin, workers=-1)
    nearest = nearest.reshape(len(corners), -1)
    half = np.arange(3) * (steps // 2)
    candidate_nodes = (half[:, None] * (steps + 1) + half[None, :]).ravel()
    return _choose_pairs(
        samples, nearest[:, candidate_nodes], np.square(distance).reshape(len(corners), -1), sites, floor
    )


def _fine_pairs(tree: cKDTree, origin: np.ndarray, sites: np.ndarray, corners: np.ndarray, cell: float) -> np.ndarray:
    """(len(corners) * TILE**2, 2) pairs of the cells of the tiles whose lower-left corners are `corners`."""
    nodes = _grid_points(cell * np.arange(TILE + 1), cell * np.arange(TILE + 1))  # shared by adjacent cells
    centres = _grid_points(cell * (np.arange(TILE) + 0.5), cell * (np.arange(TILE) + 0.5))
    node_d, node_i = tree.query((corners[:, None, :] + nodes[None]).reshape(-1, 2) + origin, workers=-1)
    centre_d, centre_i = tree.query((corners[:, None, :] + centres[None]).reshape(-1, 2) + origin, workers=-1)
    # Per cell (row-major in its tile): nodes (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1), then the centre.
    i, j = np.meshgrid(np.arange(TILE), np.arange(TILE))
    lower = j * (TILE + 1) + i
    corner_nodes = np.stack([lower, lower + 1, lower + TILE + 1, lower + TILE + 2], axis=-1).reshape(-1, 4)
    n_tiles = len(corners)
    node_i = node_i.reshape(n_tiles, -1)[:, corner_nodes]
    node_d = node_d.reshape(n_tiles, -1)[:, corner_nodes]
    nearest = np.concatenate([node_i, centre_i.reshape(n_tiles, -1, 1)], axis=2).reshape(-1, 5)
    true_d2 = np.square(np.concatenate([node_d, centre_d.reshape(n_tiles, -1, 1)], axis=2)).reshape(-1, 5)
    samples = corners[:, None, None, :] + np.concatenate([nodes[corner_nodes], centres[:, None, :]], axis=1)[None]
    pairs, _ = _choose_pairs(samples.reshape(-1, 5, 2), nearest, true_d2, sites, cell * cell)
    return pairs


def word_dtype(count: int) -> type:
    """The word type of a field of `count` sites: two indices and a flag bit in one word."""
    return np.uint32 if count <= 2**15 else np.uint64


def _pair_shift(dtype: type) -> int:
    return 8 * np.dtype(dtype).itemsize // 2 - 1


def _pack(pairs: np.ndarray, dtype: type) -> np.ndarray:
    return pairs[:, 0].astype(dtype) | (pairs[:, 1].astype(dtype) << dtype(_pair_shift(dtype)))


def unpack_pairs(packed: np.ndarray) -> np.ndarray:
    """(n, 2) int64 candidate indices of packed pairs."""
    kind = packed.dtype.type
    shift = kind(_pair_shift(kind))
    low = (kind(1) << shift) - kind(1)
    return np.column_stack([packed & low, packed >> shift]).astype(np.int64)


def _grid_points(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """(len(ys) * len(xs), 2) points of the grid xs x ys, row-major (x fastest)."""
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def _boundary_sites(tree: cKDTree, origin: np.ndarray, width: float, height: float, step: float) -> np.ndarray:
    """Indices of the nearest map points of the grid's boundary sampled every `step` metres."""
    along_x = np.linspace(0.0, width, int(np.ceil(width / step)) + 1)
    along_y = np.linspace(0.0, height, int(np.ceil(height / step)) + 1)
    ring = np.concatenate(
        [
            np.column_stack([along_x, np.zeros_like(along_x)]),
            np.column_stack([along_x, np.full_like(along_x, height)]),
            np.column_stack([np.zeros_like(along_y), along_y]),
            np.column_stack([np.full_like(along_y, width), along_y]),
        ]
    )
    _, nearest = tree.query(ring + origin, workers=-1)
    return np.unique(nearest).astype(np.int64)


def _choose_pairs(
    samples: np.ndarray, candidates: np.ndarray, true_d2: np.ndarray, sites: np.ndarray, floor: float
) -> tuple[np.ndarray, np.ndarray]:
    pairs = np.empty((len(samples), 2), dtype=np.int64)
    worst = np.empty(len(samples))
    if len(samples):
        _choose_pairs_kernel(samples, candidates, true_d2, sites, floor, pairs, worst)
    return pairs, worst


@njit(cache=True, nogil=True)
def _choose_pairs_kernel(samples, candidates, true_d2, sites, floor, pairs, worst):  # pragma: no cover - compiled
    # For each square, among its distinct candidates, the pair whose worst error over the samples,
    # (min of the two squared distances - true) / (true + floor), is smallest.
    n_squares, n_candidates = candidates.shape
    n_samples = samples.shape[1]
    distinct = np.empty(n_candidates, dtype=candidates.dtype)
    for c in range(n_squares):
        n_distinct = 0
        for u in range(n_candidates):
            candidate = candidates[c, u]
            seen = False
            for v in range(n_distinct):
                seen |= distinct[v] == candidate
            if not seen:
                distinct[n_distinct] = candidate
                n_distinct += 1
        best_error = np.inf
        best_a = distinct[0]
        best_b = distinct[0]
        for u in range(n_distinct):
            a = distinct[u]
            for v in range(u, n_distinct):
                b = distinct[v]
                error = 0.0
                for t in range(n_samples):
                    sx = samples[c, t, 0]
                    sy = samples[c, t, 1]
                    da = (sx - sites[a, 0]) ** 2 + (sy - sites[a, 1]) ** 2
                    db = (sx - sites[b, 0]) ** 2 + (sy - sites[b, 1]) ** 2
                    error = max(error, (min(da, db) - true_d2[c, t]) / (true_d2[c, t] + floor))
                    if error >= best_error:
                        break  # this pair cannot win
                if error < best_error:
                    best_error, best_a, best_b = error, a, b
        pairs[c, 0] = best_a
        pairs[c, 1] = best_b
        worst[c] = best_error


@njit(nogil=True, cache=True)
def _candidate_d2(gx, gy, site_x, site_y, words, n_cols, tiles, pairs):  # pragma: no cover - compiled
    # The smaller squared distance (in cells^2) from grid point (gx, gy), inside the grid, to the two
    # candidates of its square. `_energies` repeats these lines in its loop: called (even inlined by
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
def _energies(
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
def _kernel_energies(
    poses, origin_x, origin_y, cell, scan_x, scan_y, site_x, site_y, blocks, tiles, pairs, boundary, code, constants
):  # pragma: no cover - compiled
    # E under a kernel other than `squared`: the field's distance of each point (the one `_energies` squares:
    # the nearer candidate inside the grid, the boundary sites beyond), in metres, through rho. Point by point,
    # not vectorised: `_energies` stays the squared kernel's, to the bit.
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


def squared_distances(field: DistanceField, points: np.ndarray) -> np.ndarray:
    """The field's squared distance from each (k, 2) world point to the map, through the kernel of E.

    (E of a one-point scan at the origin, one pose per point: for tests and plots of the field.)
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    poses = np.column_stack([points, np.zeros(len(points))])
    scan = np.zeros(1)  # one point, at the sensor
    to_grid = 1.0 / field.cell
    sites = field.sites * to_grid
    sites_x, sites_y = np.ascontiguousarray(sites[:, 0]), np.ascontiguousarray(sites[:, 1])
    return _energies(
        poses,
        *field.origin,
        field.cell,
        scan,
        scan,
        0.0,
        sites_x,
        sites_y,
        field.blocks,
        field.tiles,
        field.pairs,
        field.boundary_sites,
    )


class FieldObjective(Objective):
    """E through a DistanceField built (or loaded from the cache) for this map and the scan's reach.

    Under any kernel: the field's distance d' of a point is the distance to one of its cell's candidates, never
    below the true d; rho(lambda d) <= lambda^2 rho(d) for lambda >= 1 (slambench.search.kernels), so each
    term's relative error is at most the squared kernel's, and the field's promise on E holds per kernel.
    """

    precomputed_over_reach = True  # make_objective passes a suite's common reach

    def __init__(
        self,
        map_points: np.ndarray,
        scan_points: np.ndarray,
        reach: float | None = None,
        kernel: Kernel = SQUARED_KERNEL,
    ) -> None:
        """`reach`: build the field for scans reaching that far (at least this scan's reach), so that scans of
        one sensor on one map (a suite's instances) share one field; by default this scan's own reach."""
        super().__init__(map_points, scan_points, kernel)
        started = time.perf_counter()
        own_reach = float(np.hypot(self.scan_points[:, 0], self.scan_points[:, 1]).max(initial=0.0))
        self.field, self.loaded_from_cache = field_for(self.map_points, max(own_reach, reach or 0.0))
        self.setup_seconds = time.perf_counter() - started
        # The kernel works in grid units (cells, origin at the grid's corner).
        to_grid = 1.0 / self.field.cell
        self._scan_x = np.ascontiguousarray(self.scan_points[:, 0] * to_grid)
        self._scan_y = np.ascontiguousarray(self.scan_points[:, 1] * to_grid)
        self._site_x = np.ascontiguousarray(self.field.sites[:, 0] * to_grid)
        self._site_y = np.ascontiguousarray(self.field.sites[:, 1] * to_grid)
        self._reach = float(np.hypot(self._scan_x, self._scan_y).max(initial=0.0))

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        field = self.field
        if not self.kernel.is_squared:
            return _kernel_energies(
                np.ascontiguousarray(np.atleast_2d(poses), dtype=float),
                field.origin[0],
                field.origin[1],
                field.cell,
                self._scan_x,
                self._scan_y,
                self._site_x,
                self._site_y,
                field.blocks,
                field.tiles,
                field.pairs,
                field.boundary_sites,
                self.kernel.code,
                self.kernel.constants,
            )
        return _energies(
            np.ascontiguousarray(np.atleast_2d(poses), dtype=float),
            field.origin[0],
            field.origin[1],
            field.cell,
            self._scan_x,
            self._scan_y,
            self._reach,
            self._site_x,
            self._site_y,
            field.blocks,
            field.tiles,
            field.pairs,
            field.boundary_sites,
        )
