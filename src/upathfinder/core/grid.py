"""Grids, cells, the diagonal rule and the octile heuristic (the conventions everything else shares)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from enum import Enum

import numpy as np

from upathfinder.errors import InputError

__all__ = ["Diagonal", "SQRT2", "octile", "octile_batch", "check_grid", "check_cell", "diagonal_code",
           "check_connectivity", "move_code", "manhattan"]

SQRT2 = math.sqrt(2.0)


class Diagonal(str, Enum):
    """Which diagonal moves are allowed between free cells (cost sqrt(2)).

    Attributes:
        SQUEEZE: only the target cell must be free (the UPath/TransPath rule; default).
        CUT: at least one of the two side cells must be free (corner cutting).
        NOCUT: both side cells must be free (the Moving AI benchmark rule).
    """

    SQUEEZE = "squeeze"
    CUT = "cut"
    NOCUT = "nocut"

    @classmethod
    def parse(cls, value: Diagonal | str) -> Diagonal:
        """Accept an enum member or its name (case-insensitive); raise InputError otherwise."""
        if isinstance(value, Diagonal):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            names = ", ".join(m.value for m in cls)
            raise InputError(f"unknown diagonal rule {value!r} (expected one of: {names})") from None


_CODES = {Diagonal.SQUEEZE: 0, Diagonal.CUT: 1, Diagonal.NOCUT: 2}


def diagonal_code(value: Diagonal | str) -> int:
    """The integer the compiled kernels take for a diagonal rule."""
    return _CODES[Diagonal.parse(value)]


def check_connectivity(connectivity: object) -> int:
    """Validate a grid connectivity: 8 (the default: 4 straight moves of cost 1, 4 diagonal of cost sqrt(2)
    under the diagonal rule) or 4 (straight moves only; the diagonal rule does not apply).

    Example:
        >>> check_connectivity(4)
        4
        >>> check_connectivity(6)
        Traceback (most recent call last):
        ...
        upathfinder.errors.InputError: connectivity must be 4 or 8, got 6
    """
    if isinstance(connectivity, bool) or connectivity not in (4, 8):
        raise InputError(f"connectivity must be 4 or 8, got {connectivity!r}")
    return int(connectivity)


def move_code(diagonal: Diagonal | str, connectivity: int = 8) -> int:
    """The integer the compiled kernels take for the moves: the diagonal rule's code, or 3 on a 4-connected grid.

    Example:
        >>> move_code("nocut"), move_code("nocut", 4)
        (2, 3)
    """
    code = diagonal_code(diagonal)
    return 3 if check_connectivity(connectivity) == 4 else code


def manhattan(shape: tuple[int, int] | np.ndarray, goal: Sequence[int]) -> np.ndarray:
    """Manhattan distance of every cell to ``goal``: the exact cost-to-go of an empty 4-connected grid.

    Example:
        >>> manhattan((2, 3), (0, 0)).tolist()
        [[0.0, 1.0, 2.0], [1.0, 2.0, 3.0]]
    """
    if isinstance(shape, np.ndarray):
        shape = shape.shape
    dr = np.abs(np.arange(int(shape[0]), dtype=np.float64) - int(goal[0]))[:, None]
    return dr + np.abs(np.arange(int(shape[1]), dtype=np.float64) - int(goal[1]))[None, :]


def check_grid(grid: object, name: str = "grid") -> np.ndarray:
    """Validate a grid: a 2-D numpy bool array (True = obstacle) with at least one cell.

    Returns it C-contiguous. Integer/float 0-1 arrays are refused on purpose: silently casting
    would hide an inverted convention (1 = free) that some datasets use.
    """
    if not isinstance(grid, np.ndarray):
        raise InputError(f"{name} must be a numpy bool array, got {type(grid).__name__}")
    if grid.dtype != np.bool_:
        raise InputError(f"{name} must have dtype bool (True = obstacle), got {grid.dtype}")
    if grid.ndim != 2:
        raise InputError(f"{name} must be 2-D (H, W), got shape {grid.shape}")
    if grid.shape[0] == 0 or grid.shape[1] == 0:
        raise InputError(f"{name} is empty: shape {grid.shape}")
    return np.ascontiguousarray(grid)


def _integral(v: object) -> bool:
    # bool is an int to Python, and int("3") parses: both would be a cell by accident (True -> row 1)
    if isinstance(v, bool | np.bool_ | str | bytes):
        return False
    if isinstance(v, numbers.Integral):
        return True
    return isinstance(v, float | np.floating) and math.isfinite(v) and float(v).is_integer()


def check_cell(grid: np.ndarray, cell: Sequence[int], name: str) -> tuple[int, int]:
    """Validate a (row, col) cell: two integers (not bools, not strings), in bounds, on a free cell.

    Example:
        >>> check_cell(np.zeros((2, 2), bool), (1, 0), "start")
        (1, 0)
        >>> check_cell(np.zeros((2, 2), bool), (True, 0), "start")
        Traceback (most recent call last):
        ...
        upathfinder.errors.InputError: start must be a (row, col) pair of integers, got (True, 0)
        >>> check_cell(np.zeros((2, 5), bool), (4, 1), "start")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        upathfinder.errors.InputError: start (4, 1) is out of bounds for a 2x5 grid; ... did you mean (1, 4)? ...
    """
    try:
        vals = list(cell)
        if len(vals) != 2 or not all(_integral(v) for v in vals):
            raise ValueError
        r, c = (int(v) for v in vals)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a (row, col) pair of integers, got {cell!r}") from None
    h, w = grid.shape
    if not (0 <= r < h and 0 <= c < w):
        hint = ""
        if 0 <= c < h and 0 <= r < w:  # the swapped pair fits: the usual (x, y) for (row, col) slip
            hint = (f"; cells are (row, col) with rows 0..{h - 1} and columns 0..{w - 1}: did you mean "
                    f"({c}, {r})? (Moving AI .scen files and most engines write (x, y) = (col, row))")
        raise InputError(f"{name} ({r}, {c}) is out of bounds for a {h}x{w} grid{hint}")
    if grid[r, c]:
        raise InputError(f"{name} ({r}, {c}) is an obstacle")
    return r, c


def octile(shape: tuple[int, int] | np.ndarray, goal: Sequence[int]) -> np.ndarray:
    """Octile distance of every cell to ``goal``: sqrt(2)·min(dr, dc) + |dr - dc|.

    Args:
        shape: (H, W) or a grid whose shape is used.
        goal: (row, col).

    Returns:
        float64 array (H, W).

    Example:
        >>> octile((2, 3), (0, 0)).round(3).tolist()
        [[0.0, 1.0, 2.0], [1.0, 1.414, 2.414]]
    """
    if isinstance(shape, np.ndarray):
        shape = shape.shape
    h, w = int(shape[0]), int(shape[1])
    gr, gc = int(goal[0]), int(goal[1])
    dr = np.abs(np.arange(h, dtype=np.float64) - gr)[:, None]
    dc = np.abs(np.arange(w, dtype=np.float64) - gc)[None, :]
    lo = np.minimum(dr, dc)
    return SQRT2 * lo + (np.maximum(dr, dc) - lo)


def octile_batch(shape: tuple[int, int], goals: np.ndarray) -> np.ndarray:
    """Octile maps (N, H, W) for N goals (N, 2), the same values as :func:`octile` goal by goal.

    Example:
        >>> octile_batch((1, 3), np.array([[0, 0], [0, 2]])).tolist()
        [[[0.0, 1.0, 2.0]], [[2.0, 1.0, 0.0]]]
    """
    h, w = shape
    goals = np.asarray(goals)
    dr = np.abs(np.arange(h)[None, :, None] - goals[:, 0, None, None]).astype(np.float64)
    dc = np.abs(np.arange(w)[None, None, :] - goals[:, 1, None, None]).astype(np.float64)
    lo = np.minimum(dr, dc)
    return SQRT2 * lo + (np.maximum(dr, dc) - lo)
