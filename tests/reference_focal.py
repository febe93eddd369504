"""Plain-Python focal search by its definition (FOCAL recomputed from OPEN at every step), for the tests."""

from __future__ import annotations

import math

from reference import MOVES, SQRT2, allowed, octile, q


def ref_focal(grid, start, goal, heuristic, bound, key="h", rule="squeeze"):
    """Focal search with the documented conventions; returns (found, cost, expansions, generated, path).

    Every iteration: f_min = min f over OPEN (f = g + h_oct); threshold = max(previous, bound * f_min);
    FOCAL = OPEN nodes with f <= threshold; expand FOCAL's minimum of (q(key), -q(g), row, col) with
    key = h (``"h"``) or g + h (``"gh"``); closed nodes whose g improves are re-opened. The cost returned is
    the returned path's own, summed from the start (a re-opening can leave the goal's g above it).
    """
    w = grid.shape[1]
    g = {start: 0.0}
    parent = {start: None}
    open_ = {start}
    closed = set()
    thresh = -1.0
    expansions = 0
    generated = 1

    def f(v):
        return g[v] + octile(v, goal)

    def order(v):
        hv = float(heuristic[v])
        return (q(hv if key == "h" else g[v] + hv), -q(g[v]), v[0] * w + v[1])

    while open_:
        fmin = min(f(v) for v in open_)
        thresh = max(thresh, bound * fmin)
        u = min((v for v in open_ if f(v) <= thresh), key=order)
        open_.remove(u)
        if u == goal:
            path = []
            v = u
            while v is not None:
                path.append(v)
                v = parent[v]
            path.reverse()
            cost = 0.0
            for a, b in zip(path, path[1:]):
                cost += 1.0 if a[0] == b[0] or a[1] == b[1] else SQRT2
            return True, cost, expansions, generated, path
        closed.add(u)
        expansions += 1
        r, c = u
        for dr, dc in MOVES:
            if not allowed(grid, r, c, dr, dc, rule):
                continue
            v = (r + dr, c + dc)
            gv = g[u] + (1.0 if dr == 0 or dc == 0 else SQRT2)
            if v in g and gv >= g[v]:
                continue
            closed.discard(v)
            g[v] = gv
            parent[v] = u
            open_.add(v)
            generated += 1
    return False, math.inf, expansions, generated, []
