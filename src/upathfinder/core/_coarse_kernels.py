"""Compiled kernels of the coarse planner (:mod:`upathfinder.core.coarse`): the linked block graph, its exact
Dijkstra, and the per-cell heuristic drawn from it.

Blocks are ``f`` x ``f`` squares of cells, block (R, C) holding rows R*f .. R*f+f-1 and columns C*f .. C*f+f-1
(the last row and column of blocks are smaller when the map's side is not a multiple of f). A block's 8 links
are a bit mask in the order of :data:`upathfinder.core._kernels._DR` / ``_DC`` (bits 0-3 straight, 4-7 diagonal).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from upathfinder.core._kernels import _DC, _DR, SQRT2, _move_ok, coarse_cell_h, heap_pop, heap_push


def _quad_links() -> np.ndarray:
    """_QUAD_LINKS[a, mask]: the direction bits from quad position a (0-3: row-major in a 2x2 quad of blocks) to
    every other position in ``mask``."""
    k_of = {(int(dr), int(dc)): k for k, (dr, dc) in enumerate(zip(_DR, _DC))}
    out = np.zeros((4, 16), dtype=np.uint8)
    for a in range(4):
        for mask in range(16):
            for b in range(4):
                if b != a and (mask >> b) & 1:
                    out[a, mask] |= 1 << k_of[((b >> 1) - (a >> 1), (b & 1) - (a & 1))]
    return out


_QUAD_LINKS = _quad_links()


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
                if nr < 0 or nr >= H or nc < 0 or nc >= W:
                    continue
                bit = 1 << (2 * (nr // f - qr) + (nc // f - qc))
                # a block already in the mask (the cell's own, or reached by an earlier move) needs no test
                if not mask & bit and _move_ok(blocked, H, W, r, c, nr, nc, k, diag):
                    mask |= bit
            if mask == (1 << own):
                continue
            for a in range(4):
                if not (mask >> a) & 1 or (hops < 2 and a != own):
                    continue
                links[(qr + (a >> 1)) * Wb + qc + (a & 1)] |= _QUAD_LINKS[a, mask]


@njit(cache=True)
def block_dijkstra(links, Hb, Wb, tb, dist, hk, hi):
    """Exact shortest distances over the block graph (straight link 1, diagonal sqrt 2) to block ``tb``; fills
    ``dist`` (inf where no path). ``hk``/``hi``: heap buffers of at least 8 * Hb * Wb + 8 entries."""
    dist[:] = np.inf
    dist[tb] = 0.0
    n = heap_push(hk, hi, 0, 0.0, tb)
    while n > 0:
        d, u, n = heap_pop(hk, hi, n)
        if d > dist[u]:
            continue
        lu = links[u]
        r = u // Wb
        c0 = u - r * Wb
        for k in range(8):
            if not (lu >> k) & 1:
                continue
            v = (r + _DR[k]) * Wb + c0 + _DC[k]
            dv = d + (1.0 if k < 4 else SQRT2)
            if dv < dist[v]:
                dist[v] = dv
                n = heap_push(hk, hi, n, dv, v)


@njit(cache=True)
def coarse_fill(blocked, links, dist, H, W, f, t, out):
    """The per-cell heuristic (``out``: float64, H*W) from the block distances ``dist``
    (:func:`upathfinder.core._kernels.coarse_cell_h`); inf at obstacles."""
    Wb = (W + f - 1) // f
    gr = t // W
    gc = t - gr * W
    for r in range(H):
        for c in range(W):
            i = r * W + c
            out[i] = np.inf if blocked[i] else coarse_cell_h(links, dist, H, W, f, Wb, r, c, gr, gc)
