"""The distance field's layout: `DistanceField`, its words and the pairs of candidates they pack.

Every fine cell holds two map-point indices, the candidates; a lookup computes the exact squared distance to
both and keeps the smaller, which is exact wherever the true nearest point is a candidate (interpolating a
distance field would be inexact exactly near the walls, where E's residuals are a few centimetres).
The area is cut into blocks of BLOCK x BLOCK tiles of TILE x TILE fine cells. A square that is one pair stores
the pair itself in its parent's word (flag bit 0), a refined one the offset of its children (flag bit 1): one
dependent gather per level, and a field small enough to live in the processor's caches, which is what decides
the speed of the gathers at random poses. Beyond the area, the nearest map point is that of the point where
the segment to it crosses the area's boundary: the field keeps the nearest map points of a dense sampling of
that boundary (`boundary_sites`), searched exhaustively.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

FIELD_VERSION = 2
TILE_BITS = 3
TILE = 1 << TILE_BITS  # fine cells per tile side; powers of two, so the kernel finds the squares with shifts
TILE_MASK = TILE - 1
BLOCK_BITS = 3
BLOCK = 1 << BLOCK_BITS  # tiles per block side
BLOCK_MASK = BLOCK - 1
CHILDREN = TILE * TILE  # == BLOCK * BLOCK: the children of a refined block or tile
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


def word_dtype(count: int) -> type:
    """The word type of a field of `count` sites: two indices and a flag bit in one word."""
    return np.uint32 if count <= 2**15 else np.uint64


def pair_shift(dtype: type) -> int:
    return 8 * np.dtype(dtype).itemsize // 2 - 1


def pack(pairs: np.ndarray, dtype: type) -> np.ndarray:
    return pairs[:, 0].astype(dtype) | (pairs[:, 1].astype(dtype) << dtype(pair_shift(dtype)))


def unpack_pairs(packed: np.ndarray) -> np.ndarray:
    """(n, 2) int64 candidate indices of packed pairs."""
    kind = packed.dtype.type
    shift = kind(pair_shift(kind))
    low = (kind(1) << shift) - kind(1)
    return np.column_stack([packed & low, packed >> shift]).astype(np.int64)
