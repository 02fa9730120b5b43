"""Building the distance field of a map: the pair of candidates of every square, and the levels it needs.

The candidates of a square are chosen among the nearest map points of a few samples in it (KD-tree queries,
most of the build's time), as the pair with the smallest worst error at its samples: along a straight wall
sampled more densely than the map points a cell meets at most two Voronoi regions, so the pair is exact there.
A block or a tile stays one square with one pair when that pair matches the exact value within
COARSE_TOLERANCE (relative) at its samples, else it is refined into its tiles or its fine cells; far from the
map whole blocks are one pair, so the wide ring that only the scan's reach needs costs almost nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from slambench.search.field_layout import BLOCK, CHILDREN, TILE, DistanceField, pack, word_dtype

COARSE_TOLERANCE = 0.005  # a block or tile is one pair when the pair is this close (relative) at its samples
SPACING_FACTOR = 0.75  # the fine cell is this fraction of the map points' median spacing...
FINE_CELL_LIMITS = (0.01, 0.05)  # ...within these limits (metres)
REACH_MARGIN = 1.0  # metres beyond the scan's reach covered by the field
MAX_FIELD_BYTES = 256 * 2**20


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

    block_words = pack(block_pairs, dtype) << dtype(1)
    block_words[refined] = _refined_words(len(refined), dtype)
    tile_words = pack(tile_pairs, dtype) << dtype(1)
    tile_words[fine_tiles] = _refined_words(len(fine_tiles), dtype)
    # The kernel reads tiles[0] and pairs[0] for squares that are not refined: both must exist.
    tile_words = tile_words if tile_words.size else np.zeros(1, dtype)
    pairs = pack(fine_pairs, dtype) if len(fine_pairs) else np.zeros(1, dtype)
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
