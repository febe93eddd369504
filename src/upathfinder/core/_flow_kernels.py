"""Compiled descent of a flow field (the exact cost-to-go of a backward Dijkstra), numba, cached on disk.

Flat arrays as in :mod:`upathfinder.core._kernels`. From each cell the descent takes the legal move (the same
``_move_ok`` as every search) that minimises step cost (its length, times the entered cell's cost on a cost
grid, as in the Dijkstra; ``carr=None`` is the unit-cost specialisation) + field value of the cell it enters;
among equal values (compared exactly, as floats) the first in the move order N, S, W, E, NW, NE, SW, SE wins.
The field's own relaxation gives field[u] = step + field[v] bit for bit for the cell v that last improved u, so
the minimum is at most field[u] and the field strictly decreases along the path: the descent always reaches the
goal, on a path whose cost is the field value of the start (optimal).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from upathfinder.core._kernels import SQRT2, _target


@njit(cache=True)
def descend_kernel(blocked, H, W, field, s, t, diag, path, carr):
    """Cells (flat) from s down the field to t into ``path``; returns (cells written, cost); (0, inf) when the
    field does not reach s."""
    if field[s] == np.inf:
        return 0, np.inf
    u = s
    path[0] = s
    n = 1
    cost = 0.0
    while u != t:
        best = np.inf
        bv = -1
        bstep = 0.0
        for k in range(8):
            v = _target(blocked, H, W, u, k, diag)
            if v < 0:
                continue
            step = 1.0 if k < 4 else SQRT2
            if carr is not None:
                step = step * carr[v]
            val = step + field[v]
            if val < best:
                best = val
                bv = v
                bstep = step
        if bv < 0 or n >= path.shape[0]:
            return 0, np.inf  # not a field of this grid and rule: no descent
        u = bv
        cost += bstep
        path[n] = u
        n += 1
    return n, cost


@njit(cache=True)
def descend_batch_kernel(blocked, fields, starts, goals, H, W, diag, out_cost, out_found, carr):
    """Descend N tasks: blocked (M, H*W) with M in {1, N}; fields (N, H*W), one per task's goal; carr None or
    (C, H*W) with C in {1, M}."""
    path = np.empty(H * W, dtype=np.int64)
    nm = blocked.shape[0]
    for j in range(starts.shape[0]):
        s = starts[j, 0] * W + starts[j, 1]
        t = goals[j, 0] * W + goals[j, 1]
        if carr is None:
            n, cost = descend_kernel(blocked[j if nm > 1 else 0], H, W, fields[j], s, t, diag, path, None)
        else:
            n, cost = descend_kernel(blocked[j if nm > 1 else 0], H, W, fields[j], s, t, diag, path,
                                     carr[j if carr.shape[0] > 1 else 0])
        out_cost[j] = cost
        out_found[j] = n > 0
