"""Compiled kernels of the coarse planner (:mod:`upathfinder.core.coarse`): the linked block graph, its exact
Dijkstra, and the per-cell heuristic drawn from it.

Blocks are ``f`` x ``f`` squares of cells, block (R, C) holding rows R*f .. R*f+f-1 and columns C*f .. C*f+f-1
(the last row and column of blocks are smaller when the map's side is not a multiple of f). A block's 8 links
are a bit mask in the order of :data:`upathfinder.core._kernels._DR` / ``_DC`` (bits 0-3 straight, 4-7 diagonal).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from upathfinder.core._kernels import _DC, _DR, SQRT2, _move_ok, _octile


@njit(cache=True, inline="always")
def _dir(dr, dc):
    """The direction index (``_DR``/``_DC`` order) of a block step (dr, dc) != (0, 0)."""
    if dr == 0:
        return 2 if dc < 0 else 3
    if dc == 0:
        return 0 if dr < 0 else 1
    if dr < 0:
        return 4 if dc < 0 else 5
    return 6 if dc < 0 else 7


@njit(cache=True)
def block_links(blocked, H, W, f, diag, hops, links):
    """Fill ``links`` (uint8, Hb*Wb, zeroed here) with the linked rule: blocks X and Y (8-adjacent) are joined
    when a fine path of at most ``hops`` (1 or 2) legal moves under the move code ``diag`` leads from a cell of X
    to a cell of Y, its middle cell anywhere.

    Every fine move between two blocks is such a path, so any fine path maps onto a walk of the block graph:
    a block with no coarse path to the goal's block holds no cell that reaches the goal.

    With f >= 2 a cell's 3x3 window spans at most 2 x 2 blocks (a *quad*), so the blocks a cell reaches in one
    move are a 4-bit mask of its quad, and every pair of them is 8-adjacent.
    """
    Wb = (W + f - 1) // f
    links[:] = 0
    for r in range(H):
        br = r // f
        qr = (r - 1) // f if r > 0 else 0
        if qr == br and (r + 1) // f == br:
            edge_r = False
        else:
            edge_r = True
        for c in range(W):
            if blocked[r * W + c]:
                continue
            bc = c // f
            qc = (c - 1) // f if c > 0 else 0
            if not edge_r and qc == bc and (c + 1) // f == bc:
                continue  # every neighbour is in the cell's own block
            own = 2 * (br - qr) + (bc - qc)
            mask = 1 << own
            for k in range(8):
                nr = r + _DR[k]
                nc = c + _DC[k]
                if _move_ok(blocked, H, W, r, c, nr, nc, k, diag):
                    mask |= 1 << (2 * (nr // f - qr) + (nc // f - qc))
            if mask == (1 << own):
                continue
            for a in range(4):
                if not (mask >> a) & 1 or (hops < 2 and a != own):
                    continue
                ar = qr + (a >> 1)
                ac = qc + (a & 1)
                for b in range(4):
                    if b == a or not (mask >> b) & 1:
                        continue
                    k = _dir((b >> 1) - (a >> 1), (b & 1) - (a & 1))
                    links[ar * Wb + ac] |= np.uint8(1 << k)


@njit(cache=True)
def block_dijkstra(links, Hb, Wb, tb, dist, hk, hi):
    """Exact shortest distances over the block graph (straight link 1, diagonal sqrt 2) to block ``tb``; fills
    ``dist`` (inf where no path). ``hk``/``hi``: heap buffers of at least 8 * Hb * Wb + 8 entries."""
    dist[:] = np.inf
    dist[tb] = 0.0
    hk[0] = 0.0
    hi[0] = tb
    n = 1
    while n > 0:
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
        if d > dist[u]:
            continue
        lu = links[u]
        if lu == 0:
            continue
        r = u // Wb
        c0 = u - r * Wb
        for k in range(8):
            if not (lu >> k) & 1:
                continue
            v = (r + _DR[k]) * Wb + c0 + _DC[k]
            dv = d + (1.0 if k < 4 else SQRT2)
            if dv < dist[v]:
                dist[v] = dv
                j = n
                while j > 0:
                    p = (j - 1) >> 1
                    if dv < hk[p]:
                        hk[j] = hk[p]
                        hi[j] = hi[p]
                        j = p
                    else:
                        break
                hk[j] = dv
                hi[j] = v
                n += 1


@njit(cache=True, inline="always")
def _rect_octile(r, c, r0, r1, c0, c1):
    """Octile distance from cell (r, c) to the nearest cell of the rectangle rows r0..r1, columns c0..c1."""
    dr = r0 - r if r < r0 else (r - r1 if r > r1 else 0)
    dc = c0 - c if c < c0 else (c - c1 if c > c1 else 0)
    if dr < dc:
        return SQRT2 * dr + (dc - dr)
    return SQRT2 * dc + (dr - dc)


@njit(cache=True)
def coarse_fill(blocked, links, dist, H, W, f, t, out):
    """The per-cell heuristic (``out``: float64, H*W): the least, over the cell's own block X and the blocks Y
    linked to X, of (octile distance from the cell to Y's cells) + f * D(Y), at least the octile distance to the
    goal; inf at obstacles and where X has no path to the goal's block."""
    Wb = (W + f - 1) // f
    gr = t // W
    gc = t - gr * W
    for r in range(H):
        br = r // f
        for c in range(W):
            bc = c // f
            x = br * Wb + bc
            i = r * W + c
            best = f * dist[x]
            if best == np.inf or blocked[i]:
                out[i] = np.inf
                continue
            lx = links[x]
            for k in range(8):
                if not (lx >> k) & 1:
                    continue
                yr = br + _DR[k]
                yc = bc + _DC[k]
                e = _rect_octile(r, c, yr * f, min(yr * f + f - 1, H - 1), yc * f, min(yc * f + f - 1, W - 1))
                e += f * dist[yr * Wb + yc]
                if e < best:
                    best = e
            ho = _octile(r, c, gr, gc)
            out[i] = best if best > ho else ho
