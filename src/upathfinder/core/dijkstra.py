"""Ground truth: exact cost-to-go h* (backward Dijkstra) and the correction factor cf = h_oct / h*."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from upathfinder.core._lazy import kernels as K
from upathfinder.core.grid import Diagonal, check_cell, check_grid, diagonal_code, octile
from upathfinder.errors import InputError

__all__ = ["dijkstra", "dijkstra_batch", "correction_factor", "learned_heuristic", "CF_FLOOR"]

CF_FLOOR = 1e-9


def dijkstra(grid: np.ndarray, goal: Sequence[int], diagonal: Diagonal | str = Diagonal.SQUEEZE) -> np.ndarray:
    """Exact cost-to-go to ``goal`` from every cell.

    Args:
        grid: bool (H, W), True = obstacle.
        goal: (row, col) of a free cell.
        diagonal: the diagonal rule (use the one the search uses).

    Returns:
        float64 (H, W): h*, ``inf`` at obstacles and at cells that cannot reach the goal.

    Example:
        >>> import numpy as np
        >>> dijkstra(np.zeros((1, 3), dtype=bool), (0, 0)).tolist()
        [[0.0, 1.0, 2.0]]
    """
    grid = check_grid(grid)
    t = check_cell(grid, goal, "goal")
    H, W = grid.shape
    out = np.empty((1, H * W), dtype=np.float64)
    K.dijkstra_batch_kernel(grid.view(np.uint8).reshape(1, H * W), np.array([t], dtype=np.int64), H, W,
                            diagonal_code(diagonal), out)
    return out.reshape(H, W)


def dijkstra_batch(grids: np.ndarray, goals: np.ndarray, diagonal: Diagonal | str = Diagonal.SQUEEZE) -> np.ndarray:
    """``dijkstra`` for N tasks in one compiled call: grids (N, H, W) or (H, W), goals (N, 2) -> (N, H, W)."""
    if not isinstance(grids, np.ndarray) or grids.dtype != np.bool_ or grids.ndim not in (2, 3):
        raise InputError("grids must be a bool array (N, H, W) or (H, W)")
    g3 = grids[None] if grids.ndim == 2 else grids
    goals = np.asarray(goals)
    if goals.ndim != 2 or goals.shape[1] != 2 or goals.dtype.kind not in "iu":
        raise InputError(f"goals must be an integer array (N, 2), got {goals.dtype} {goals.shape}")
    n = goals.shape[0]
    if g3.shape[0] not in (1, n):
        raise InputError(f"grids has {g3.shape[0]} maps for {n} goals")
    H, W = g3.shape[1:]
    goals = np.ascontiguousarray(goals, dtype=np.int64)
    idx = np.arange(n) if g3.shape[0] == n else np.zeros(n, dtype=np.int64)
    r, c = goals[:, 0], goals[:, 1]
    if ((r < 0) | (r >= H) | (c < 0) | (c >= W)).any():
        j = int(np.argmax((r < 0) | (r >= H) | (c < 0) | (c >= W)))
        raise InputError(f"goal {j} ({r[j]}, {c[j]}) is out of bounds for a {H}x{W} grid")
    if g3[idx, r, c].any():
        j = int(np.argmax(g3[idx, r, c]))
        raise InputError(f"goal {j} ({r[j]}, {c[j]}) is an obstacle")
    out = np.empty((n, H * W), dtype=np.float64)
    blocked = np.ascontiguousarray(g3).view(np.uint8).reshape(g3.shape[0], H * W)
    K.dijkstra_batch_kernel(blocked, goals, H, W, diagonal_code(diagonal), out)
    return out.reshape(n, H, W)


def cf_from_hstar(grid: np.ndarray, goal: Sequence[int], hstar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cf and training mask from an already computed h* (see ``correction_factor``)."""
    H, W = grid.shape
    cf = np.empty(H * W, dtype=np.float64)
    mask = np.empty(H * W, dtype=np.bool_)
    K.cf_kernel(np.ascontiguousarray(grid).view(np.uint8).ravel(), H, W, int(goal[0]) * W + int(goal[1]),
                np.ascontiguousarray(hstar, dtype=np.float64).ravel(), cf, mask)
    return cf.reshape(H, W), mask.reshape(H, W)


def correction_factor(grid: np.ndarray, goal: Sequence[int],
                      diagonal: Diagonal | str = Diagonal.SQUEEZE) -> tuple[np.ndarray, np.ndarray]:
    """The learning target cf = h_oct / h* and the loss mask.

    Returns:
        (cf, mask): cf float64 (H, W) in [0, 1]: h_oct / h* at reachable free non-goal cells, 1 at the goal,
        0 at free cells that cannot reach the goal, 1 (a dummy) at obstacles; mask bool = free & not goal.

    Example:
        >>> import numpy as np
        >>> cf, mask = correction_factor(np.zeros((1, 3), dtype=bool), (0, 0))
        >>> cf.tolist(), mask.tolist()
        ([[1.0, 1.0, 1.0]], [[False, True, True]])
    """
    grid = check_grid(grid)
    hstar = dijkstra(grid, goal, diagonal)
    return cf_from_hstar(grid, goal, hstar)


def learned_heuristic(cf: np.ndarray, goal: Sequence[int]) -> np.ndarray:
    """The heuristic A* uses with a predicted cf: h = h_oct / max(cf, 1e-9)."""
    cf = np.asarray(cf, dtype=np.float64)
    if cf.ndim != 2:
        raise InputError(f"cf must be 2-D (H, W), got shape {cf.shape}")
    if np.isnan(cf).any():
        raise InputError("cf contains NaN")
    return octile(cf.shape, goal) / np.maximum(cf, CF_FLOOR)
