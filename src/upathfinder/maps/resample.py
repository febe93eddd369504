"""Downsampling rules for boolean obstacle maps (True = obstacle).

No source fixes UPF's rules; these keep walls and corridors (docs/maps.md has the measurements):

- :func:`half_pool` (Baldur's Gate 512 -> 64/128, street 2x): an output cell is an obstacle when at least half
  of its source block is. Ties go to obstacle, so a wall that fills half a block survives.
- :func:`any_pool_window` (HouseExpo): an output cell is an obstacle when any source pixel in it is, for
  fractional cell sizes; thin (sub-cell) walls always survive.
"""

from __future__ import annotations

import numpy as np

from upathfinder.errors import InputError

__all__ = ["block_fraction", "half_pool", "any_pool_window", "edges"]


def edges(n_src: int, n_out: int) -> np.ndarray:
    """Source index where each of ``n_out`` equal output bins starts (``n_out + 1`` values, last = ``n_src``).

    Example:
        >>> edges(10, 4).tolist()
        [0, 2, 5, 7, 10]
    """
    return (np.arange(n_out + 1, dtype=np.int64) * n_src) // n_out


def block_fraction(grid: np.ndarray, out_shape: tuple[int, int]) -> np.ndarray:
    """Obstacle fraction of each output cell's source block (blocks of near-equal size for any ratio).

    Example:
        >>> g = np.zeros((4, 4), bool); g[0, :2] = True
        >>> block_fraction(g, (2, 2)).tolist()
        [[0.5, 0.0], [0.0, 0.0]]
    """
    grid = np.asarray(grid, dtype=bool)
    h, w = grid.shape
    oh, ow = out_shape
    if not (1 <= oh <= h and 1 <= ow <= w):
        raise InputError(f"cannot downsample a {h}x{w} map to {oh}x{ow}")
    if h % oh == 0 and w % ow == 0:  # the common case, exactly one reshape
        fh, fw = h // oh, w // ow
        return grid.reshape(oh, fh, ow, fw).mean(axis=(1, 3))
    er, ec = edges(h, oh), edges(w, ow)
    sums = np.add.reduceat(np.add.reduceat(grid.astype(np.int32), er[:-1], axis=0), ec[:-1], axis=1)
    return sums / np.outer(np.diff(er), np.diff(ec))


def half_pool(grid: np.ndarray, out_shape: tuple[int, int]) -> np.ndarray:
    """Downsample: obstacle where at least half of the source block is obstacle.

    Example:
        >>> g = np.zeros((4, 4), bool); g[:, 1] = True   # a one-cell wall
        >>> half_pool(g, (2, 2)).tolist()
        [[True, False], [True, False]]
    """
    return block_fraction(grid, out_shape) >= 0.5


def any_pool_window(img: np.ndarray, r0: float, c0: float, cell: float, out_side: int,
                    fill: bool = True) -> np.ndarray:
    """Any-obstacle rasterisation of a square window of ``img`` into ``out_side`` cells of ``cell`` pixels.

    The window starts at pixel (r0, c0); output cell (i, j) covers source pixels
    ``[floor(r0 + i * cell), floor(r0 + (i + 1) * cell))`` (at least one) and the same for columns. Pixels
    outside ``img`` count as ``fill`` (obstacle by default).

    Example:
        >>> img = np.zeros((10, 10), bool); img[:, 5] = True
        >>> any_pool_window(img, 0, 0, 2.5, 4)[0].tolist()
        [False, False, True, False]
    """
    img = np.asarray(img, dtype=bool)
    if cell <= 0 or out_side < 1:
        raise InputError(f"cell size must be > 0 and out_side >= 1, got {cell}, {out_side}")
    idx = np.arange(out_side + 1, dtype=np.float64) * cell
    er = np.floor(r0 + idx).astype(np.int64)
    ec = np.floor(c0 + idx).astype(np.int64)
    er[1:] = np.maximum(er[1:], er[:-1] + 1)
    ec[1:] = np.maximum(ec[1:], ec[:-1] + 1)
    # pad the image so every window pixel exists, then pool with reduceat on the shifted edges
    lo_r, hi_r = min(er[0], 0), max(er[-1], img.shape[0])
    lo_c, hi_c = min(ec[0], 0), max(ec[-1], img.shape[1])
    canvas = np.full((hi_r - lo_r, hi_c - lo_c), fill, dtype=bool)
    canvas[-lo_r: -lo_r + img.shape[0], -lo_c: -lo_c + img.shape[1]] = img
    er, ec = er - lo_r, ec - lo_c
    sub = canvas[er[0]: er[-1], ec[0]: ec[-1]]
    rows = np.logical_or.reduceat(sub, er[:-1] - er[0], axis=0)
    return np.logical_or.reduceat(rows, ec[:-1] - ec[0], axis=1)
