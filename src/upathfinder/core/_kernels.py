"""Compiled search kernels (numba, cached on disk so compilation happens once per machine).

Everything here works on flat arrays: cell index i = row * W + col, ``blocked`` is uint8 (1 = obstacle).
The A* OPEN list is an indexed binary heap (decrease-key) on the exact key (q(f), -q(g), index) with
q(x) = round(x * 2**20); ordering by the flat index is ordering by (row, col).
The move code ``diag`` is the diagonal rule's (0 squeeze, 1 cut, 2 nocut) or 3 for a 4-connected grid (no
diagonal moves; the built-in heuristic is then the Manhattan distance).
Per-cell costs (:mod:`upathfinder.core.costs`): with a cost row ``carr`` a move costs its length times ``carr`` at
the cell it enters and the built-in heuristic is scaled by ``hscale`` (the smallest cost). ``carr=None`` is the
unit-cost path: numba compiles a separate specialisation for a None argument and prunes every ``carr is not
None`` branch from it, so that machine code is the unit-cost search as it was, with no test left in its loops.
Per-call buffers are reset by stamping (a buffer entry is valid only when its stamp equals the call's), so
solving many tasks never clears arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SQRT2 = math.sqrt(2.0)
QSCALE = float(1 << 20)
# f values are clamped here before quantisation so that q(f) always fits an int64.
FMAX = float(1 << 40)

_DR = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)
_DC = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)


@njit(cache=True, inline="always")
def _less(a1, a2, b1, b2):
    # Bitwise, not short-circuit: branch-free compares measured ~20% faster on the heap's hot path.
    return (a1 < b1) | ((a1 == b1) & (a2 < b2))


@njit(cache=True, inline="always")
def _sift_up(k1, k2, node, pos, j, a, b, v):
    while j > 0:
        p = (j - 1) >> 1
        if _less(a, b, k1[p], k2[p]):
            k1[j] = k1[p]
            k2[j] = k2[p]
            node[j] = node[p]
            pos[node[j]] = j
            j = p
        else:
            break
    k1[j] = a
    k2[j] = b
    node[j] = v
    pos[v] = j


@njit(cache=True, inline="always")
def _sift_down(k1, k2, node, pos, n, k, a, b, v):
    """Place (a, b, v) at position k of a heap of size n and move it down to where it belongs."""
    while True:
        c = 2 * k + 1
        if c >= n:
            break
        if c + 1 < n and _less(k1[c + 1], k2[c + 1], k1[c], k2[c]):
            c += 1
        if _less(k1[c], k2[c], a, b):
            k1[k] = k1[c]
            k2[k] = k2[c]
            node[k] = node[c]
            pos[node[k]] = k
            k = c
        else:
            break
    k1[k] = a
    k2[k] = b
    node[k] = v
    pos[v] = k


@njit(cache=True, inline="always")
def _pop(k1, k2, node, pos, n):
    """Remove the root of a heap of size n (> 0); return its node."""
    u = node[0]
    n -= 1
    if n > 0:
        _sift_down(k1, k2, node, pos, n, 0, k1[n], k2[n], node[n])
    return u


@njit(cache=True, inline="always")
def _q(x):
    if x > FMAX:
        x = FMAX
    return np.int64(np.rint(x * QSCALE))


@njit(cache=True, inline="always")
def _octile(r, c, gr, gc):
    dr = abs(r - gr)
    dc = abs(c - gc)
    if dr < dc:
        return SQRT2 * dr + (dc - dr)
    return SQRT2 * dc + (dr - dc)


@njit(cache=True, inline="always")
def _base_h(r, c, gr, gc, diag):
    """The built-in heuristic: octile on 8-connected grids, Manhattan on 4-connected ones (move code 3)."""
    if diag == 3:
        return 1.0 * (abs(r - gr) + abs(c - gc))
    return _octile(r, c, gr, gc)


@njit(cache=True, inline="always")
def _move_ok(blocked, H, W, r, c, nr, nc, k, diag):
    """Whether the move k from (r, c) to (nr, nc) stays on the grid, lands on a free cell and obeys the
    move code (:func:`~upathfinder.core.grid.move_code`: 0 squeeze, 1 cut, 2 nocut, 3 no diagonal at all).

    The one neighbour test of every kernel (A*, focal, Dijkstra), so they search the same graph.
    """
    if nr < 0 or nr >= H or nc < 0 or nc >= W:
        return False
    if blocked[nr * W + nc]:
        return False
    if k < 4 or diag == 0:
        return True
    if diag == 3:
        return False
    s1 = blocked[r * W + nc]
    s2 = blocked[nr * W + c]
    if diag == 1:
        return not (s1 and s2)
    return not (s1 or s2)


@njit(cache=True, inline="always")
def _target(blocked, H, W, u, k, diag):
    """The cell (flat) that move k leads to from cell u when ``_move_ok`` allows it, else -1."""
    r = u // W
    c = u - r * W
    nr = r + _DR[k]
    nc = c + _DC[k]
    if not _move_ok(blocked, H, W, r, c, nr, nc, k, diag):
        return -1
    return nr * W + nc


@njit(cache=True, inline="always")
def _open_start(g, seen, parent, k1, k2, node, pos, s, key, stamp):
    """OPEN = {s} with g = 0 and heap key ``key`` (the first step of every search on these buffers)."""
    g[s] = 0.0
    seen[s] = stamp
    parent[s] = -1
    _sift_up(k1, k2, node, pos, 0, key, np.int64(s), s)


@njit(cache=True, inline="always")
def _close(closed, order, record, u, expansions, stamp):
    """Mark u closed; with ``record`` write it at ``order[expansions]`` while there is room. Returns the new
    expansion count."""
    closed[u] = stamp
    if record and expansions < order.shape[0]:
        order[expansions] = u
    return expansions + 1


@njit(cache=True, inline="always")
def _relax(g, seen, parent, k1, k2, node, pos, n, u, v, gv, a, bits, stamp, in_open):
    """Give v the cost gv through u and key (a, -q(gv), v): push it, or move it up when already in OPEN.
    Returns OPEN's new size."""
    seen[v] = stamp
    g[v] = gv
    parent[v] = u
    b = ((-_q(gv)) << bits) | v
    if in_open:
        _sift_up(k1, k2, node, pos, pos[v], a, b, v)
        return n
    _sift_up(k1, k2, node, pos, n, a, b, v)
    return n + 1


@njit(cache=True)
def alloc_workspace(cells):
    """``new_workspace`` inside compiled code (the batch kernels' buffers)."""
    return (np.empty(cells, dtype=np.float64), np.zeros(cells, dtype=np.int64), np.zeros(cells, dtype=np.int64),
            np.empty(cells, dtype=np.int64), np.empty(cells, dtype=np.int64), np.empty(cells + 1, dtype=np.int64),
            np.empty(cells + 1, dtype=np.int64), np.empty(cells + 1, dtype=np.int64))


@njit(cache=True, inline="always")
def heap_push(hk, hi, n, d, v):
    """Push (d, v) onto the binary min-heap hk/hi of size n; returns the new size."""
    j = n
    while j > 0:
        p = (j - 1) >> 1
        if d < hk[p]:
            hk[j] = hk[p]
            hi[j] = hi[p]
            j = p
        else:
            break
    hk[j] = d
    hi[j] = v
    return n + 1


@njit(cache=True, inline="always")
def heap_pop(hk, hi, n):
    """Remove the root of the min-heap hk/hi of size n (> 0); returns (d, v, new size)."""
    d = hk[0]
    u = hi[0]
    n -= 1
    if n > 0:
        kd = hk[n]
        ki = hi[n]
        k = 0
        while True:
            c = 2 * k + 1
            if c >= n:
                break
            if c + 1 < n and hk[c + 1] < hk[c]:
                c += 1
            if hk[c] < kd:
                hk[k] = hk[c]
                hi[k] = hi[c]
                k = c
            else:
                break
        hk[k] = kd
        hi[k] = ki
    return d, u, n


@njit(cache=True)
def coarse_state_into(links, Wb, f, tb, sb, dist, done, hk, hi, size):
    """The lazy coarse heuristic of one goal block ``tb``: (links, dist, closed, heap keys, heap items, heap size,
    f, Wb, sb). A reverse resumable A* (Silver 2005) from tb towards the start's block ``sb`` on the block graph
    (octile distance in blocks, consistent, so a closed block's distance is exact) runs only as far as
    :func:`_coarse_h` asks: an ellipse around the start and the goal instead of a Dijkstra's disc.

    The buffers (dist and done of Hb * Wb entries, the heap of 8 * Hb * Wb + 8, the heap size of 1) are reset
    here: a thread reuses them for every goal instead of allocating megabytes per query."""
    dist[:] = np.inf
    done[:] = 0
    dist[tb] = 0.0
    size[0] = heap_push(hk, hi, 0, _block_h(tb, sb, Wb), tb)
    return links, dist, done, hk, hi, size, f, Wb, sb


@njit(cache=True, inline="always")
def _block_h(u, sb, Wb):
    r = u // Wb
    return _octile(r, u - r * Wb, sb // Wb, sb - (sb // Wb) * Wb)


@njit(cache=True, inline="always")
def _settle(cs, b):
    """Resume the goal's block search until block b is closed, or nothing is left (b unreachable)."""
    links, dist, done, hk, hi, size, f, Wb, sb = cs
    n = size[0]
    while done[b] == 0 and n > 0:
        key, u, n = heap_pop(hk, hi, n)
        d = dist[u]
        if done[u] or key > d + _block_h(u, sb, Wb):
            continue  # a stale entry: u was pushed again with a shorter distance
        done[u] = 1
        lu = links[u]
        r = u // Wb
        c = u - r * Wb
        for k in range(8):
            if (lu >> k) & 1:
                v = (r + _DR[k]) * Wb + c + _DC[k]
                dv = d + (1.0 if k < 4 else SQRT2)
                if done[v] == 0 and dv < dist[v]:
                    dist[v] = dv
                    n = heap_push(hk, hi, n, dv + _block_h(v, sb, Wb), v)
    size[0] = n


@njit(cache=True, inline="always")
def rect_octile(r, c, r0, r1, c0, c1):
    """Octile distance from cell (r, c) to the nearest cell of the rectangle rows r0..r1, columns c0..c1."""
    dr = r0 - r if r < r0 else (r - r1 if r > r1 else 0)
    dc = c0 - c if c < c0 else (c - c1 if c > c1 else 0)
    if dr < dc:
        return SQRT2 * dr + (dc - dr)
    return SQRT2 * dc + (dr - dc)


@njit(cache=True, inline="always")
def coarse_cell_h(links, dist, H, W, f, Wb, r, c, gr, gc):
    """The coarse heuristic of cell (r, c) from block distances ``dist`` (the rule of
    :mod:`upathfinder.core.coarse`): max(h_oct, min over the own block X and the blocks Y linked to it of
    octile(cell, Y) + f D(Y)); inf where D(X) is inf."""
    br = r // f
    bc = c // f
    x = br * Wb + bc
    best = f * dist[x]
    if best == np.inf:
        return np.inf
    lx = links[x]
    for k in range(8):
        if (lx >> k) & 1:
            yr = br + _DR[k]
            yc = bc + _DC[k]
            e = rect_octile(r, c, yr * f, min(yr * f + f - 1, H - 1), yc * f, min(yc * f + f - 1, W - 1))
            e += f * dist[yr * Wb + yc]
            if e < best:
                best = e
    ho = _octile(r, c, gr, gc)
    return best if best > ho else ho


@njit(cache=True, inline="always")
def _coarse_h(cs, H, W, r, c, gr, gc):
    """:func:`coarse_cell_h` with the blocks it reads settled first."""
    links = cs[0]
    f = cs[6]
    Wb = cs[7]
    br = r // f
    bc = c // f
    x = br * Wb + bc
    _settle(cs, x)
    lx = links[x]
    for k in range(8):
        if (lx >> k) & 1:
            _settle(cs, (br + _DR[k]) * Wb + bc + _DC[k])
    return coarse_cell_h(links, cs[1], H, W, f, Wb, r, c, gr, gc)


@njit(cache=True)
def astar_kernel(blocked, H, W, s, t, hmode, harr, weight, diag, reopen, bits,
                 g, seen, closed, parent, pos, k1, k2, node, stamp, order, record, carr, hscale, cs=None):
    """One A* search. Returns (found, cost, expansions, generated); fills g/parent/closed under ``stamp``.

    With ``record`` the flat index of the j-th expanded node is written to ``order[j]`` while j < len(order)
    (the caller sizes it; a reopening search can expand more nodes than there are cells).

    OPEN is an indexed binary heap (decrease-key, one entry per node) on k1 = q(f) and
    k2 = -q(g) * 2**bits + index, which orders exactly like (q(f), -q(g), row, col).
    hmode 0: octile heuristic computed on the fly (times ``hscale``); 1: per-cell values in ``harr`` (inf = prune
    the cell). ``carr``: the per-cell costs, or None (module docstring). ``cs``: None, or the state of a goal's
    coarse heuristic (:func:`coarse_state_into`), which then replaces ``hmode``: h is computed when a cell is first
    generated, running the goal's block Dijkstra only as far as that cell needs (the same values as the
    precomputed :func:`upathfinder.core._coarse_kernels.coarse_fill`).
    """
    gr = t // W
    gc = t % W
    if cs is not None:
        h0 = _coarse_h(cs, H, W, s // W, s % W, gr, gc)
    elif hmode == 0:
        h0 = _base_h(s // W, s % W, gr, gc, diag)
        if carr is not None:
            h0 = hscale * h0
    else:
        h0 = harr[s]
    _open_start(g, seen, parent, k1, k2, node, pos, s, _q(weight * h0), stamp)
    n = 1
    generated = 1
    expansions = 0
    while n > 0:
        u = _pop(k1, k2, node, pos, n)
        n -= 1
        gu = g[u]
        if u == t:
            return True, (path_cost(parent, s, t, W, carr) if reopen else gu), expansions, generated
        expansions = _close(closed, order, record, u, expansions, stamp)
        r = u // W
        c = u - r * W
        for k in range(8):
            nr = r + _DR[k]
            nc = c + _DC[k]
            if not _move_ok(blocked, H, W, r, c, nr, nc, k, diag):
                continue
            v = nr * W + nc
            step = 1.0 if k < 4 else SQRT2
            if carr is not None:
                step = step * carr[v]
            gv = gu + step
            in_open = False
            if seen[v] == stamp:
                if gv >= g[v]:
                    continue
                if closed[v] == stamp:
                    if not reopen:
                        continue
                    closed[v] = -1
                else:
                    in_open = True
            if cs is not None:
                # harr caches each generated cell's h for this search (a cell is generated again when its g
                # improves); seen[v] == stamp says it was computed here
                if seen[v] == stamp:
                    hv = harr[v]
                else:
                    hv = _coarse_h(cs, H, W, nr, nc, gr, gc)
                    if hv == np.inf:
                        continue
                    harr[v] = hv
            elif hmode == 0:
                hv = _base_h(nr, nc, gr, gc, diag)
                if carr is not None:
                    hv = hscale * hv
            else:
                hv = harr[v]
                if hv == np.inf:
                    continue
            n = _relax(g, seen, parent, k1, k2, node, pos, n, u, v, gv, _q(gv + weight * hv), bits, stamp, in_open)
            generated += 1
    return False, np.inf, expansions, generated


@njit(cache=True)
def trace_path(parent, s, t):
    """Flat indices from s to t following parent pointers."""
    n = 1
    v = t
    while v != s:
        v = parent[v]
        n += 1
    out = np.empty(n, dtype=np.int64)
    v = t
    for j in range(n - 1, -1, -1):
        out[j] = v
        if j > 0:
            v = parent[v]
    return out


@njit(cache=True)
def path_cost(parent, s, t, W, carr):
    """The cost of the path that the parent pointers give from s to t, summed from s as g is.

    A search that re-opens closed nodes can improve a node's g after its descendants were generated: their
    parent pointers then lead through the better route while their own g still counts the old one, so the goal's
    g can exceed the cost of the path it returns. The path's own cost is what is returned with it; where
    nothing was improved the two agree to the last bit (the same additions in the same order). ``carr``: the
    per-cell costs, or None, as in ``astar_kernel``.
    """
    nodes = trace_path(parent, s, t)
    cost = 0.0
    for j in range(1, nodes.shape[0]):
        a = nodes[j - 1]
        b = nodes[j]
        step = 1.0 if (a // W == b // W or a % W == b % W) else SQRT2
        if carr is not None:
            step = step * carr[b]
        cost += step
    return cost


def key_bits(cells: int) -> int:
    """Bits reserved for the cell index in the packed heap key."""
    return max(1, int(cells - 1).bit_length())


def new_workspace(cells: int):
    """Buffers for astar_kernel on grids of ``cells`` cells (stamps start at 0 = invalid): g, seen, closed,
    parent, pos, k1, k2, node."""
    return alloc_workspace(cells)


@njit(cache=True)
def astar_batch_kernel(blocked, starts, goals, hmode, harr, weight, diag, reopen, H, W, bits,
                       out_cost, out_exp, out_gen, out_found, carr, hscale):
    """Solve N tasks: blocked (M, H*W) with M in {1, N}; harr (K, H*W) with K in {1, N}; carr None (unit costs) or
    (C, H*W) with C in {1, M} (its row follows the map's)."""
    g, seen, closed, parent, pos, k1, k2, node = alloc_workspace(H * W)
    no_order = np.empty(0, dtype=np.int64)
    nm = blocked.shape[0]
    nh = harr.shape[0]
    for j in range(starts.shape[0]):
        b = blocked[j if nm > 1 else 0]
        hrow = harr[j if nh > 1 else 0]
        s = starts[j, 0] * W + starts[j, 1]
        t = goals[j, 0] * W + goals[j, 1]
        if carr is None:
            found, cost, ex, gen = astar_kernel(b, H, W, s, t, hmode, hrow, weight, diag, reopen, bits,
                                                g, seen, closed, parent, pos, k1, k2, node, j + 1,
                                                no_order, False, None, 1.0)
        else:
            found, cost, ex, gen = astar_kernel(b, H, W, s, t, hmode, hrow, weight, diag, reopen, bits,
                                                g, seen, closed, parent, pos, k1, k2, node, j + 1,
                                                no_order, False, carr[j if carr.shape[0] > 1 else 0], hscale)
        out_cost[j] = cost
        out_exp[j] = ex
        out_gen[j] = gen
        out_found[j] = found


@njit(cache=True)
def dijkstra_kernel(blocked, H, W, t, diag, dist, hk, hi, carr):
    """Backward Dijkstra from t over free cells; fills ``dist`` (inf where unreachable). With a cost row ``carr``
    (not None) the move from a neighbour into the settled cell u costs its length times ``carr[u]`` (the cell it
    enters)."""
    dist[:] = np.inf
    dist[t] = 0.0
    n = heap_push(hk, hi, 0, 0.0, t)
    while n > 0:
        d, u, n = heap_pop(hk, hi, n)
        if d > dist[u]:
            continue
        r = u // W
        c0 = u % W
        for k in range(8):
            nr = r + _DR[k]
            nc = c0 + _DC[k]
            # The rules are symmetric (side cells are shared by both directions), so forward moves
            # out of u give the same graph as backward moves into u.
            if not _move_ok(blocked, H, W, r, c0, nr, nc, k, diag):
                continue
            v = nr * W + nc
            step = 1.0 if k < 4 else SQRT2
            if carr is not None:
                step = step * carr[u]
            dv = d + step
            if dv < dist[v]:
                dist[v] = dv
                n = heap_push(hk, hi, n, dv, v)


@njit(cache=True)
def dijkstra_batch_kernel(blocked, goals, H, W, diag, out, carr):
    """Backward Dijkstra for N goals: blocked (M, H*W) with M in {1, N}; carr None or (C, H*W) with C in {1, M}."""
    cells = H * W
    hk = np.empty(8 * cells + 8, dtype=np.float64)
    hi = np.empty(8 * cells + 8, dtype=np.int64)
    nm = blocked.shape[0]
    for j in range(goals.shape[0]):
        t = goals[j, 0] * W + goals[j, 1]
        if carr is None:
            dijkstra_kernel(blocked[j if nm > 1 else 0], H, W, t, diag, out[j], hk, hi, None)
        else:
            dijkstra_kernel(blocked[j if nm > 1 else 0], H, W, t, diag, out[j], hk, hi,
                            carr[j if carr.shape[0] > 1 else 0])


@njit(cache=True)
def cf_kernel(blocked, H, W, t, hstar, cf, mask, diag):
    """cf = min(1, h_base / h*) (h_base: octile, Manhattan for move code 3) at reachable free non-goal cells, 1 at
    the goal and obstacles, 0 where unreachable.

    The min: h* >= h_oct exactly, but h* is a float sum along a path and h_oct a closed form, so the ratio can
    exceed 1 by a few ulps (1 + 1.8e-15 seen on 512x512); the target's range is [0, 1] exactly.
    """
    gr = t // W
    gc = t % W
    for i in range(H * W):
        if blocked[i]:
            cf[i] = 1.0
            mask[i] = False
            continue
        mask[i] = i != t
        h = hstar[i]
        if i == t:
            cf[i] = 1.0
        elif h == np.inf:
            cf[i] = 0.0
        else:
            cf[i] = min(1.0, _base_h(i // W, i % W, gr, gc, diag) / h)
