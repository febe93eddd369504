"""Progress bars for long jobs (items/s and ETA), written to stderr so stdout stays clean for --json.

On a terminal this is tqdm's bar. When stderr is not a terminal (a log file, a pipe, CI) tqdm's ``\\r`` updates
would make one very long line, so the bar prints a plain line every few seconds instead
(``predict upath: 320/500 tasks, 41.2 tasks/s, ETA 4 s``) and one line when it ends.

Work that runs inside one call (the network's batches inside ``predict_cf``) moves the bar through
:func:`report_batch`: the caller opens ``with batches_to(bar.update):`` and the loop reports each batch.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from contextvars import ContextVar
from typing import TypeVar

from tqdm import tqdm

__all__ = ["progress", "PlainBar", "PhaseBars", "batches_to", "report_batch", "format_seconds", "PLAIN_INTERVAL_S"]

T = TypeVar("T")

#: Seconds between two plain lines when stderr is not a terminal.
PLAIN_INTERVAL_S = 5.0

_on_batch: ContextVar[Callable[[int], object] | None] = ContextVar("upathfinder_on_batch", default=None)


def format_seconds(s: float | None) -> str:
    """A duration for a progress line: ``4 s``, ``2 min 05 s``, ``1 h 02 min``; ``?`` when unknown.

    Example:
        >>> [format_seconds(x) for x in (3.6, 125, 3720, None)]
        ['4 s', '2 min 05 s', '1 h 02 min', '?']
    """
    if s is None or s != s or s == float("inf"):
        return "?"
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class PlainBar(tqdm):
    """A tqdm bar that prints whole lines (no ``\\r``, no cursor moves): at most every ``mininterval`` seconds
    while it moves, and once at the end with the overall rate and time.

    Example:
        >>> import io
        >>> f = io.StringIO()
        >>> with PlainBar(total=4, desc="predict upath", unit="task", file=f, mininterval=0) as bar:
        ...     _ = bar.update(3), bar.update(1)
        >>> lines = f.getvalue().splitlines()
        >>> lines[0].split(",")[0], lines[-1].split(", ")[-1].split(" in ")[0], "\\r" in f.getvalue()
        ('predict upath: 3/4 tasks', 'done', False)
    """

    def line(self) -> str:
        """The current state as one line: ``desc: n/total units, rate units/s, ETA t`` (``done in t`` at the end)."""
        d = self.format_dict
        n, total, elapsed, unit = d["n"], d["total"], d["elapsed"], d["unit"]
        rate = d["rate"] or (n / elapsed if elapsed > 0 and n else None)
        head = f"{d['prefix']}: " if d["prefix"] else ""
        parts = [f"{head}{n:g}/{total:g} {unit}s" if total else f"{head}{n:g} {unit}s"]
        if rate:
            parts.append(f"{rate:.1f} {unit}s/s")
        if total and n >= total:
            parts.append(f"done in {format_seconds(elapsed)}")
        elif getattr(self, "_final", False):  # closed before the end: interrupted, or an error
            parts.append(f"stopped after {format_seconds(elapsed)}")
        elif total and n:
            parts.append(f"ETA {format_seconds((total - n) / rate) if rate else '?'}")
        if d["postfix"]:
            parts.append(str(d["postfix"]).lstrip(", "))
        return ", ".join(parts)

    def display(self, msg: str | None = None, pos: int | None = None) -> bool:
        if msg is not None:  # tqdm clearing its line: nothing to clear in a log
            return False
        key = (self.n, self.postfix)
        # no "0/N" line (the first line comes with the first progress), and nothing twice for the same state
        if self.n and key != getattr(self, "_last_key", None):
            self.fp.write(self.line() + "\n")
            self.fp.flush()
            self._last_key = key
        return True

    def clear(self, nolock: bool = False) -> None:
        """Nothing to erase: a printed line stays."""

    def moveto(self, n: int) -> None:
        """No cursor moves in a log (several bars just print their lines in turn)."""

    def close(self) -> None:
        # getattr, as tqdm's own close does: a signal during __init__ leaves a half-built bar for __del__ to close
        if not getattr(self, "disable", True) and getattr(self, "last_print_t", None) is not None:
            self._ema_dt = lambda: None  # the last line shows the overall rate
            self._final = True  # so that line says "done in"
            self.display()
        self.leave = False  # tqdm's own close then writes nothing more
        super().close()


def progress(iterable: Iterable[T] | None = None, *, total: int | None = None, desc: str = "",
             unit: str = "it", disable: bool | None = None, delay: float = 0.0) -> Iterator[T] | tqdm:
    """Wrap an iterable (or make a manual bar) showing count, items/s and ETA.

    Not disabled when stderr is not a terminal, on purpose: logs of background jobs should show progress too,
    as plain lines (:class:`PlainBar`). Set ``UPATHFINDER_PROGRESS=0`` to silence it. ``delay``: seconds before
    the bar first shows, so a set-up step that is usually quick shows a bar only when it is slow.

    Example:
        >>> for _ in progress(range(3), desc="demo", disable=True):
        ...     pass
    """
    if disable is None:
        disable = os.environ.get("UPATHFINDER_PROGRESS", "1") == "0"
    tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
    if tty:
        return tqdm(iterable, total=total, desc=desc, unit=unit, disable=disable, file=sys.stderr,
                    dynamic_ncols=True, mininterval=0.5, smoothing=0.1, delay=delay)
    return PlainBar(iterable, total=total, desc=desc, unit=unit, disable=disable, file=sys.stderr,
                    mininterval=PLAIN_INTERVAL_S, miniters=1, smoothing=0.1, delay=delay)


@contextlib.contextmanager
def batches_to(update: Callable[[int], object]) -> Iterator[None]:
    """Within the block, every :func:`report_batch` call (e.g. one per network batch) calls ``update(n)``.

    Example:
        >>> seen = []
        >>> with batches_to(seen.append):
        ...     report_batch(32); report_batch(8)
        >>> report_batch(5)  # outside: nobody listens
        >>> seen
        [32, 8]
    """
    token = _on_batch.set(update)
    try:
        yield
    finally:
        _on_batch.reset(token)


def report_batch(n: int) -> None:
    """Tell the innermost :func:`batches_to` listener (if any) that ``n`` more items are done."""
    cb = _on_batch.get()
    if cb is not None:
        cb(n)


class PhaseBars:
    """The bars of a run with a heuristic phase then a search phase, per block of tasks: ``predict NAME``
    (moved per network batch inside :meth:`predicting`) and ``search NAME`` (opened when the first search
    starts, so its rate is the search's). Without a heuristic phase (``predict=False``) one bar, ``NAME``.

    Example:
        >>> bars = PhaseBars("upath", 4, 4, predict=True, disable=True)
        >>> with bars.predicting():
        ...     report_batch(2); report_batch(2)
        >>> bars.predicted(4); bars.searched(4); bars.close()
    """

    def __init__(self, name: str, predict_total: int, search_total: int, *, predict: bool,
                 disable: bool | None = None):
        self._name, self._total, self._disable, self._phases = name, search_total, disable, predict
        self._predict = progress(total=predict_total, desc=f"predict {name}", unit="task",
                                 disable=disable if predict else True)
        self._search = None if predict else progress(total=search_total, desc=name, unit="task", disable=disable)

    def predicting(self) -> contextlib.AbstractContextManager:
        """The block in which the heuristic's batches move the predict bar (:func:`report_batch`)."""
        return batches_to(self._predict.update)

    def predicted(self, done: int) -> None:
        """``done`` tasks have their heuristic (also moves heuristics that do not report per batch)."""
        self._predict.update(done - self._predict.n)
        if done >= self._predict.total:
            self._predict.close()
        self._open_search()  # the search of these tasks starts now: its clock too

    def _open_search(self) -> None:
        if self._search is None:
            self._search = progress(total=self._total, desc=f"search {self._name}", unit="task",
                                    disable=self._disable)

    def searched(self, n: int) -> None:
        """``n`` more tasks searched (the search pool's callback)."""
        self._open_search()
        self._search.update(n)

    def close(self) -> None:
        self._predict.close()
        if self._search is not None:
            self._search.close()
