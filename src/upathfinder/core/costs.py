"""Per-cell traversal costs: the cost grid rule, stated once here.

A cost grid is a real (H, W) array of the map's shape: every value >= 1 or ``inf`` (blocked, like an obstacle);
NaN, a value below 1 and a wrong shape are refused with one line naming the grid (its file on the command line),
the value and the cell. A move costs its length (1 straight, sqrt(2) diagonal) times the cost of the cell it
*enters*; the diagonal rule and the connectivity are those of the move rule (:class:`~upathfinder.core.grid.Moves`),
with ``inf`` cells counted as obstacles there too. The built-in heuristic becomes the octile (Manhattan when
4-connected) distance times the smallest cost of a free cell: no move costs less than its length times that
minimum, so it stays admissible and consistent. All costs 1 is the unit-cost grid, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from upathfinder.errors import InputError

__all__ = ["CostGrid", "check_costs", "cost_grid", "kernel_costs"]


def check_costs(costs: object, shape: tuple[int, ...], name: str = "costs") -> np.ndarray:
    """Validate a cost grid (the rule in the module docstring); return it as C-contiguous float64.

    Args:
        costs: the per-cell costs.
        shape: the map's (H, W), or (N, H, W) for N maps.
        name: what the message names (the file on the command line).

    Example:
        >>> check_costs(np.array([[1.0, np.inf]]), (1, 2)).tolist()
        [[1.0, inf]]
        >>> check_costs(np.array([[1.0, 0.5]]), (1, 2), "c.npy")
        Traceback (most recent call last):
        ...
        upathfinder.errors.InputError: c.npy: cost 0.5 at cell (0, 1) is below 1 (costs are >= 1, inf = blocked)
    """
    if not isinstance(costs, np.ndarray) or costs.dtype.kind not in "fiu":
        desc = f"dtype {costs.dtype}" if isinstance(costs, np.ndarray) else type(costs).__name__
        raise InputError(f"{name}: a cost grid must be a real-valued numpy array, got {desc}")
    if costs.shape != tuple(shape):
        raise InputError(f"{name}: cost grid has shape {costs.shape}, the map needs {tuple(shape)}")
    c = np.ascontiguousarray(costs, dtype=np.float64)
    nan = np.isnan(c)
    if nan.any():
        raise InputError(f"{name}: cost NaN at cell {_cell(np.argwhere(nan)[0])} (costs are >= 1, inf = blocked)")
    low = c < 1.0
    if low.any():
        at = np.argwhere(low)[0]
        raise InputError(f"{name}: cost {c[tuple(at)]:g} at cell {_cell(at)} is below 1 (costs are >= 1, "
                         "inf = blocked)")
    return c


def _cell(at: np.ndarray) -> tuple[int, ...]:
    return tuple(int(x) for x in at)


@dataclass(frozen=True)
class CostGrid:
    """A validated cost grid as the compiled searches take it.

    Attributes:
        blocked: the map with every ``inf`` cell added to its obstacles (bool, the map's shape).
        flat: the costs (K, H*W) float64, K = 1 or one row per map; 1 at blocked cells (never entered).
        floor: the smallest cost of a free cell (1.0 when there is none): the built-in heuristic's factor.
    """

    blocked: np.ndarray
    flat: np.ndarray
    floor: float


def cost_grid(grid: np.ndarray, costs: object, name: str = "costs") -> CostGrid:
    """Apply a cost grid to a map (bool (H, W), or (N, H, W) with costs (H, W) shared or (N, H, W)).

    Example:
        >>> cg = cost_grid(np.zeros((1, 3), bool), np.array([[2.0, np.inf, 3.0]]))
        >>> cg.blocked.tolist(), cg.flat.tolist(), cg.floor
        ([[False, True, False]], [[2.0, 1.0, 3.0]], 2.0)
    """
    shapes = (grid.shape,) if grid.ndim == 2 else (grid.shape, grid.shape[1:])
    shape = next((s for s in shapes if isinstance(costs, np.ndarray) and costs.shape == s), grid.shape[-2:])
    c = check_costs(costs, shape, name)
    blocked = grid | np.isinf(c)
    free = ~blocked
    floor = float(np.broadcast_to(c, blocked.shape)[free].min()) if free.any() else 1.0
    flat = np.where(blocked, 1.0, c) if c.shape == blocked.shape else np.where(np.isinf(c), 1.0, c)
    hw = grid.shape[-2] * grid.shape[-1]
    return CostGrid(blocked, np.ascontiguousarray(flat.reshape(-1, hw)), floor)




def kernel_costs(grids: np.ndarray, costs: object,
                 name: str = "costs") -> tuple[np.ndarray, np.ndarray | None, float]:
    """What the compiled searches take for an optional cost grid: (the map with ``inf`` cells blocked, cost rows
    (K, H*W), heuristic factor); for None the map itself, None (the kernels' unit-cost specialisation) and 1.0.

    Example:
        >>> g, rows, floor = kernel_costs(np.zeros((1, 2), bool), np.array([[1.5, np.inf]]))
        >>> g.tolist(), rows.tolist(), floor
        ([[False, True]], [[1.5, 1.0]], 1.5)
    """
    if costs is None:
        return grids, None, 1.0
    cg = cost_grid(grids, costs, name)
    return cg.blocked, cg.flat, cg.floor
