"""Benchmark inputs shared by several scripts: the street maps of ``../shared/data`` (optional data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def street_maps(resolution: int, count: int) -> np.ndarray | None:
    """The first ``count`` street maps at ``resolution`` (256, 512 or 1024), None when the data is missing."""
    f = SHARED / "movingai_street" / "street.npz"
    if not f.exists() or count == 0:
        return None
    return np.load(f)[f"maps_{resolution}"][:count]
