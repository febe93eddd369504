"""Progress bars for long jobs (items/s and ETA), written to stderr so stdout stays clean for --json."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

from tqdm import tqdm

__all__ = ["progress"]

T = TypeVar("T")


def progress(iterable: Iterable[T] | None = None, *, total: int | None = None, desc: str = "",
             unit: str = "it", disable: bool | None = None, delay: float = 0.0) -> Iterator[T] | tqdm:
    """Wrap an iterable (or make a manual bar) showing count, items/s and ETA.

    Disabled when stderr is not a terminal and ``UPATHFINDER_PROGRESS`` is not ``1`` is *not* done on purpose:
    logs of background jobs should show progress too. Set ``UPATHFINDER_PROGRESS=0`` to silence it. ``delay``:
    seconds before the bar first shows, so a set-up step that is usually quick shows a bar only when it is slow.

    Example:
        >>> for _ in progress(range(3), desc="demo", disable=True):
        ...     pass
    """
    if disable is None:
        disable = os.environ.get("UPATHFINDER_PROGRESS", "1") == "0"
    return tqdm(iterable, total=total, desc=desc, unit=unit, disable=disable, file=sys.stderr,
                dynamic_ncols=True, mininterval=0.5, smoothing=0.1, delay=delay)
