"""Independent plain-Python references for the tests (heapq A* with the documented tie rule)."""

from __future__ import annotations

import heapq
import math
from collections import deque

import numpy as np

SQRT2 = math.sqrt(2.0)
MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]


def q(x: float) -> int:
    return int(round(min(x, float(1 << 40)) * (1 << 20)))


def allowed(grid, r, c, dr, dc, rule):
    h, w = grid.shape
    nr, nc = r + dr, c + dc
    if not (0 <= nr < h and 0 <= nc < w) or grid[nr, nc]:
        return False
    if dr == 0 or dc == 0 or rule == "squeeze":
        return True
    s1, s2 = grid[r, nc], grid[nr, c]
    return not (s1 and s2) if rule == "cut" else not (s1 or s2)


def octile(a, b):
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return SQRT2 * min(dr, dc) + abs(dr - dc)


def ref_astar(grid, start, goal, rule="squeeze", weight=1.0, heuristic=None, reopen=False):
    """Decrease-key A* emulated with a dict of current keys; returns (found, cost, expansions, path)."""
    def h(cell):
        return octile(cell, goal) if heuristic is None else float(heuristic[cell])

    g = {start: 0.0}
    parent = {start: None}
    closed = set()
    heap = [(q(weight * h(start)), 0, start[0], start[1], 0.0)]
    expansions = 0
    while heap:
        _, _, r, c, gu = heapq.heappop(heap)
        u = (r, c)
        if u in closed or gu != g[u]:
            continue
        if u == goal:
            path = []
            while u is not None:
                path.append(u)
                u = parent[u]
            return True, gu, expansions, path[::-1]
        closed.add(u)
        expansions += 1
        for dr, dc in MOVES:
            if not allowed(grid, r, c, dr, dc, rule):
                continue
            v = (r + dr, c + dc)
            gv = gu + (1.0 if dr == 0 or dc == 0 else SQRT2)
            if v in g and gv >= g[v]:
                continue
            if v in closed:
                if not reopen:
                    continue
                closed.discard(v)
            hv = h(v)
            if hv == math.inf:
                continue
            g[v] = gv
            parent[v] = u
            heapq.heappush(heap, (q(gv + weight * hv), -q(gv), v[0], v[1], gv))
    return False, math.inf, expansions, []


def scipy_dijkstra(grid, goal, rule="squeeze"):
    """h* via scipy.sparse.csgraph on an explicitly built graph."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    h, w = grid.shape
    rows, cols, vals = [], [], []
    for r in range(h):
        for c in range(w):
            if grid[r, c]:
                continue
            for dr, dc in MOVES:
                if allowed(grid, r, c, dr, dc, rule):
                    rows.append(r * w + c)
                    cols.append((r + dr) * w + c + dc)
                    vals.append(1.0 if dr == 0 or dc == 0 else SQRT2)
    m = coo_matrix((vals, (rows, cols)), shape=(h * w, h * w)).tocsr()
    d = dijkstra(m, directed=True, indices=goal[0] * w + goal[1])
    out = d.reshape(h, w)
    out[grid] = np.inf
    return out


def path_cost(path, grid, rule):
    """Cost of a path, asserting every step is a legal move under ``rule``."""
    cost = 0.0
    for (r, c), (nr, nc) in zip(path, path[1:]):
        dr, dc = nr - r, nc - c
        assert max(abs(dr), abs(dc)) == 1, f"non-adjacent step {(r, c)} -> {(nr, nc)}"
        assert allowed(grid, r, c, dr, dc, rule), f"illegal move {(r, c)} -> {(nr, nc)} under {rule}"
        cost += 1.0 if dr == 0 or dc == 0 else SQRT2
    return cost


def grid_tasks(max_side: int = 18, max_density: float = 0.6):
    """Hypothesis strategy: (grid, start, goal) on a random grid (any side 1..max_side), start and goal free."""
    from hypothesis import strategies as st

    @st.composite
    def draw_task(draw):
        h, w = draw(st.integers(1, max_side)), draw(st.integers(1, max_side))
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        grid = rng.random((h, w)) < draw(st.floats(0.0, max_density))
        free = np.argwhere(~grid)
        if len(free) == 0:
            grid[0, 0] = False
            free = np.argwhere(~grid)
        i, j = rng.integers(0, len(free), 2)
        return grid, tuple(int(x) for x in free[i]), tuple(int(x) for x in free[j])

    return draw_task()


def bfs_moves(grid, goal, steps):
    """Fewest moves to ``goal`` over the ``(dr, dc)`` ``steps`` between free cells (inf where unreachable)."""
    h, w = grid.shape
    d = np.full((h, w), np.inf)
    d[goal] = 0
    q = deque([goal])
    while q:
        r, c = q.popleft()
        for dr, dc in steps:
            nr, nc = r + dr, c + dc
            if 0 <= nr < h and 0 <= nc < w and not grid[nr, nc] and d[nr, nc] == np.inf:
                d[nr, nc] = d[r, c] + 1
                q.append((nr, nc))
    return d
