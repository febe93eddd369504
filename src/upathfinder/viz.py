"""Pictures in the style of the UPath paper's Fig. 1: obstacles black, expanded cells magenta, path green."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from upathfinder.core.result import SearchResult
from upathfinder.io.atomic import atomic_open

__all__ = ["search_rgb", "save_search_png", "draw_search", "save_figure"]

OBSTACLE = (0.12, 0.12, 0.12)
FREE = (1.0, 1.0, 1.0)
EXPANDED = (0.93, 0.35, 0.93)
PATH = (0.10, 0.70, 0.20)
START = (0.10, 0.35, 0.95)
GOAL = (0.95, 0.20, 0.15)


def search_rgb(grid: np.ndarray, result: SearchResult | None = None) -> np.ndarray:
    """RGB float image (H, W, 3) of a grid with a search's expanded cells and path."""
    img = np.empty(grid.shape + (3,), dtype=np.float64)
    img[:] = FREE
    img[grid] = OBSTACLE
    if result is not None:
        img[result.closed & ~grid] = EXPANDED
        for r, c in result.path:
            img[r, c] = PATH
    return img


def draw_search(ax, grid: np.ndarray, result: SearchResult | None, start: Sequence[int], goal: Sequence[int],
                title: str | None = None) -> None:
    """Draw one search on a matplotlib axis."""
    ax.imshow(search_rgb(grid, result), interpolation="nearest")
    size = max(8.0, 600.0 / max(grid.shape))
    ax.scatter([start[1]], [start[0]], s=size, c=[START], marker="o", edgecolors="white", linewidths=0.8,
               zorder=3, label="start")
    ax.scatter([goal[1]], [goal[0]], s=size * 1.4, c=[GOAL], marker="*", edgecolors="white", linewidths=0.6,
               zorder=3, label="goal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)


def save_figure(fig, path: str | os.PathLike, dpi: int = 120) -> None:
    """Save a matplotlib figure as PNG atomically (temp file + rename), creating the folder, and close it."""
    import matplotlib.pyplot as plt

    os.makedirs(os.path.dirname(os.fspath(path)) or ".", exist_ok=True)
    try:
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi, bbox_inches="tight")
    finally:
        plt.close(fig)


def save_search_png(path: str | os.PathLike, grid: np.ndarray, result: SearchResult, start: Sequence[int],
                    goal: Sequence[int], title: str | None = None) -> None:
    """Write a PNG of one search (expanded cells magenta, path green, start blue, goal red)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    side = 6.0 if max(grid.shape) > 128 else 4.5
    fig, ax = plt.subplots(figsize=(side, side * grid.shape[0] / grid.shape[1] + 0.4))
    draw_search(ax, grid, result, start, goal, title)
    save_figure(fig, path)
