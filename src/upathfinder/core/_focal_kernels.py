"""Compiled focal search (numba, disk-cached), on the flat arrays and conventions of ``_kernels``.

OPEN is split in two so that FOCAL is maintained incrementally instead of by rescanning OPEN:

- ``R`` (the rest): open nodes not in FOCAL, a heap on (f, index) with f = g + h_oct as a float64 key, so its
  root is the exact minimum f of R;
- ``F`` (FOCAL): a heap on the learned key (q(key), -q(g), index), the A* tie rule with the learned key in
  place of f; the node to expand is its root;
- ``M``: the same FOCAL nodes on (f, index), so that f_min = min(f of R's root, f of M's root) is exact.

Each iteration raises the threshold to max(threshold, bound * f_min) and moves R's nodes with f <= threshold
into FOCAL (popping R's root, so the cost is the nodes that actually enter). Since h_oct is consistent, f_min
never decreases (every inserted f is at least the f of the node expanded), so a node in FOCAL stays eligible;
the running maximum makes that exact in floating point too. A node whose g improves is updated where it is
(F and M, or R, moving to FOCAL when it now qualifies); a closed node whose g improves is re-opened.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from upathfinder.core._kernels import (
    _DC,
    _DR,
    SQRT2,
    _less,
    _move_ok,
    _octile,
    _pop,
    _q,
    _sift_down,
    _sift_up,
    path_cost,
)

_IN_R = 1
_IN_F = 2


@njit(cache=True, inline="always")
def _update(k1, k2, node, pos, n, j, a, b, v):
    """Give the entry at position j the key (a, b), in either direction."""
    if _less(a, b, k1[j], k2[j]):
        _sift_up(k1, k2, node, pos, j, a, b, v)
    else:
        _sift_down(k1, k2, node, pos, n, j, a, b, v)


@njit(cache=True, inline="always")
def _remove(k1, k2, node, pos, n, j):
    """Remove the entry at position j of a heap of size n; return the new size."""
    n -= 1
    if j != n:
        _update(k1, k2, node, pos, n, j, k1[n], k2[n], node[n])
    return n


@njit(cache=True, inline="always")
def _focal_key(keymode, gv, hv, bits, v):
    # keymode 0: h_learned; 1: g + h_learned. Ties as in A*: larger g first, then the cell index.
    x = hv if keymode == 0 else gv + hv
    return _q(x), ((-_q(gv)) << bits) | v


@njit(cache=True)
def focal_kernel(blocked, H, W, s, t, harr, bound, keymode, diag, bits,
                 g, fv, seen, closed, parent, where,
                 rk, rb, rn, rp, fk, fb, fn, fp, mk, mb, mn, mp, stamp):
    """One focal search. Returns (found, cost, expansions, generated); fills g/parent/closed under ``stamp``.

    Expansions count nodes closed when the goal is popped (start counted, goal not, a re-expansion counted
    again); generated counts pushes onto OPEN (the start, new nodes, improvements), as in ``astar_kernel``.
    """
    gr = t // W
    gc = t % W
    g[s] = 0.0
    seen[s] = stamp
    parent[s] = -1
    fv[s] = _octile(s // W, s % W, gr, gc)
    _sift_up(rk, rb, rn, rp, 0, fv[s], np.int64(s), s)
    where[s] = _IN_R
    nr = 1
    nf = 0
    nm = 0
    generated = 1
    expansions = 0
    thresh = -1.0
    while nr + nf > 0:
        fmin = np.inf
        if nr > 0:
            fmin = rk[0]
        if nm > 0 and mk[0] < fmin:
            fmin = mk[0]
        th = bound * fmin
        if th > thresh:
            thresh = th
        while nr > 0 and rk[0] <= thresh:
            v = _pop(rk, rb, rn, rp, nr)
            nr -= 1
            a, b = _focal_key(keymode, g[v], harr[v], bits, v)
            _sift_up(fk, fb, fn, fp, nf, a, b, v)
            nf += 1
            _sift_up(mk, mb, mn, mp, nm, fv[v], np.int64(v), v)
            nm += 1
            where[v] = _IN_F
        u = _pop(fk, fb, fn, fp, nf)
        nf -= 1
        nm = _remove(mk, mb, mn, mp, nm, mp[u])
        where[u] = 0
        gu = g[u]
        if u == t:
            return True, path_cost(parent, s, t, W, None), expansions, generated
        closed[u] = stamp
        expansions += 1
        r = u // W
        c = u - r * W
        for k in range(8):
            vr = r + _DR[k]
            vc = c + _DC[k]
            if not _move_ok(blocked, H, W, r, c, vr, vc, k, diag):
                continue
            v = vr * W + vc
            gv = gu + (1.0 if k < 4 else SQRT2)
            state = 0
            if seen[v] == stamp:
                if gv >= g[v]:
                    continue
                if closed[v] == stamp:
                    closed[v] = -1  # re-open: the bound needs every improvement (Pearl & Kim's A*_eps)
                else:
                    state = where[v]
            seen[v] = stamp
            g[v] = gv
            parent[v] = u
            f = gv + _octile(vr, vc, gr, gc)
            fv[v] = f
            if state == _IN_F:
                a, b = _focal_key(keymode, gv, harr[v], bits, v)
                _update(fk, fb, fn, fp, nf, fp[v], a, b, v)
                _update(mk, mb, mn, mp, nm, mp[v], f, np.int64(v), v)
            elif f <= thresh:
                if state == _IN_R:
                    nr = _remove(rk, rb, rn, rp, nr, rp[v])
                a, b = _focal_key(keymode, gv, harr[v], bits, v)
                _sift_up(fk, fb, fn, fp, nf, a, b, v)
                nf += 1
                _sift_up(mk, mb, mn, mp, nm, f, np.int64(v), v)
                nm += 1
                where[v] = _IN_F
            elif state == _IN_R:
                _update(rk, rb, rn, rp, nr, rp[v], f, np.int64(v), v)
            else:
                _sift_up(rk, rb, rn, rp, nr, f, np.int64(v), v)
                nr += 1
                where[v] = _IN_R
            generated += 1
    return False, np.inf, expansions, generated


def new_focal_workspace(cells: int):
    """Buffers for focal_kernel on grids of ``cells`` cells (stamps start at 0 = invalid)."""
    n = cells + 1

    def heap(key_dtype):
        return (np.empty(n, dtype=key_dtype), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64),
                np.empty(n, dtype=np.int64))

    return (np.empty(cells, dtype=np.float64), np.empty(cells, dtype=np.float64),
            np.zeros(cells, dtype=np.int64), np.zeros(cells, dtype=np.int64), np.empty(cells, dtype=np.int64),
            np.zeros(cells, dtype=np.int64), *heap(np.float64), *heap(np.int64), *heap(np.float64))


@njit(cache=True)
def focal_batch_kernel(blocked, starts, goals, harr, bound, keymode, diag, H, W, bits,
                       out_cost, out_exp, out_gen, out_found):
    """Solve N tasks: blocked (M, H*W) with M in {1, N}; harr (K, H*W) with K in {1, N}."""
    cells = H * W
    n1 = cells + 1
    g = np.empty(cells, dtype=np.float64)
    fv = np.empty(cells, dtype=np.float64)
    seen = np.zeros(cells, dtype=np.int64)
    closed = np.zeros(cells, dtype=np.int64)
    parent = np.empty(cells, dtype=np.int64)
    where = np.zeros(cells, dtype=np.int64)
    rk = np.empty(n1, dtype=np.float64)
    rb = np.empty(n1, dtype=np.int64)
    rn = np.empty(n1, dtype=np.int64)
    rp = np.empty(n1, dtype=np.int64)
    fk = np.empty(n1, dtype=np.int64)
    fb = np.empty(n1, dtype=np.int64)
    fn = np.empty(n1, dtype=np.int64)
    fp = np.empty(n1, dtype=np.int64)
    mk = np.empty(n1, dtype=np.float64)
    mb = np.empty(n1, dtype=np.int64)
    mn = np.empty(n1, dtype=np.int64)
    mp = np.empty(n1, dtype=np.int64)
    nm = blocked.shape[0]
    nh = harr.shape[0]
    for j in range(starts.shape[0]):
        b = blocked[j if nm > 1 else 0]
        hrow = harr[j if nh > 1 else 0]
        s = starts[j, 0] * W + starts[j, 1]
        t = goals[j, 0] * W + goals[j, 1]
        found, cost, ex, gen = focal_kernel(b, H, W, s, t, hrow, bound, keymode, diag, bits,
                                            g, fv, seen, closed, parent, where,
                                            rk, rb, rn, rp, fk, fb, fn, fp, mk, mb, mn, mp, j + 1)
        out_cost[j] = cost
        out_exp[j] = ex
        out_gen[j] = gen
        out_found[j] = found
