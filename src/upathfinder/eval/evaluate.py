"""Run planners over a suite against the A* baseline: per-task arrays, Table 1 aggregates, JSON and tables.

How a planner is run (the same for all of them, so runtimes compare):

1. *Heuristic phase* (``predict_s``), in this process: ``planner.heuristics(...)`` on blocks of tasks at the
   given batch size -- the network including tensor preparation and ``h_oct / cf`` for learned planners, the
   Dijkstra for ``oracle``, the user function of a :class:`~upathfinder.planners.HeuristicPlanner`, nothing (0 s)
   for ``astar``/``wastar``. A block is a multiple of the batch size, so the batches are those of one call
   over the whole suite. One untimed call on one task first loads the model and the device (CUDA context,
   kernels).
2. *Search phase* (``search_s``): ``astar_batch`` with the planner's weight on chunks of tasks, in ``workers``
   processes. Maps and heuristics reach the workers through memory-mapped files (no pickling of big arrays),
   so the phase costs what the core costs plus a per-chunk call. Results do not depend on ``workers``.

The phases alternate block by block and never overlap, so ``runtime_s = predict_s + search_s`` exactly.

Baseline: ``astar`` always runs, on every task, because every ratio is against it. It appears in the output
(table and JSON ``planners``) only when it was requested; its run is then shared, not repeated. Every planner
runs on every task of the suite (that is what ``runtime_s`` times); the metrics use the kept tasks only (see
:mod:`upathfinder.eval.metrics`).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import multiprocessing as mp
import os
import platform
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from upathfinder.core.astar import astar_batch
from upathfinder.errors import InputError
from upathfinder.eval.metrics import aggregate, keep_mask, task_ratios
from upathfinder.io.atomic import atomic_write_text
from upathfinder.io.suite import Suite, load_suite
from upathfinder.planners import AStarPlanner, LearnedPlanner, Planner, get_planner
from upathfinder.progress import progress as _progress

__all__ = ["PlannerRun", "EvalResult", "Evaluator", "evaluate", "run_planners", "prepare_planners",
           "resolve_suite", "default_workers", "machine_info", "atomic_write_text", "RUNTIME_KEYS"]

#: Keys of the ``all`` aggregate that only the whole-suite summary has.
RUNTIME_KEYS = ("runtime_s", "predict_s", "search_s")
_BLOCK_BYTES = 64 << 20  # heuristic maps per block: bounds memory (20k tasks of 128x128 would be 2.6 GB)
_BLOCK_TASKS = 512  # ... and keeps the progress bar moving while a slow network predicts
_DEVICE_RE = re.compile(r"^(cpu|auto|cuda(:\d+)?|mps)$")


def default_workers() -> int:
    """Worker processes used when none are given: every core this process may run on.

    Example:
        >>> default_workers() >= 1
        True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def resolve_suite(suite: Suite | str | os.PathLike, per_topology: int | None = None) -> tuple[Suite, str]:
    """A suite and the path it came from, from a :class:`Suite`, a named suite or a file.

    Args:
        suite: a Suite, ``"upf64"``/``"upf128"`` (built and cached on first use), or a ``.npz`` path.
        per_topology: keep only the first N tasks of each topology.

    Raises:
        FormatError: the file is missing or not a valid suite.

    Example:
        >>> s = Suite(np.zeros((2, 4, 4), bool), np.zeros((2, 2), np.int64), np.full((2, 2), 3),
        ...           np.array(["a", "b"]), np.full(2, 3 * 2 ** 0.5))
        >>> resolve_suite(s, per_topology=1)[1]
        '<memory>'
    """
    if isinstance(suite, Suite):
        s, where = suite, suite.source or "<memory>"
    else:
        from upathfinder.suites import NAMED_SUITES, ensure_named_suite

        text = os.fspath(suite)
        if text in NAMED_SUITES and not os.path.exists(text):
            where = str(ensure_named_suite(text))
        else:
            where = text
        s = load_suite(where)
    if per_topology is not None:
        s = s.select(per_topology=int(per_topology))
    return s, where


def machine_info() -> dict:
    """Where the numbers were measured: platform, CPU, core counts, library versions (torch not imported).

    Example:
        >>> sorted(machine_info())[:3]
        ['cpu', 'cpu_count', 'gpu']
    """
    from importlib.metadata import PackageNotFoundError, version

    def ver(pkg: str) -> str | None:
        try:
            return version(pkg)
        except PackageNotFoundError:
            return None

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info = {"platform": platform.platform(), "python": platform.python_version(), "cpu": cpu,
            "cpu_count": os.cpu_count(), "usable_cores": default_workers(), "numpy": np.__version__,
            "numba": ver("numba"), "torch": ver("torch"), "gpu": None}
    torch = sys.modules.get("torch")  # only ask about GPUs when torch is already loaded (it costs seconds)
    if torch is not None and torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(0)
    return info


def _device_label(device: str) -> str:
    if device.startswith("cuda"):
        import torch

        idx = torch.device(device).index or 0
        return f"{device} ({torch.cuda.get_device_name(idx)})"
    return device


# ----------------------------------------------------------------------------------------------- workers

_WORKER_MAPS: dict[str, np.ndarray] = {}


def _open_mapped(path: str) -> np.ndarray:
    a = _WORKER_MAPS.get(path)
    if a is None:
        # "c" (copy-on-write), not "r": numba types read-only arrays differently, and a second signature
        # would be compiled (seconds) in every worker instead of loaded from the cache
        a = _WORKER_MAPS[path] = np.load(path, mmap_mode="c")
    return a


def _rows(idx: np.ndarray) -> slice | np.ndarray:
    # A contiguous run of tasks becomes a slice (a view, no copy): the usual case, runs go in file order.
    if idx.size and int(idx[-1]) - int(idx[0]) == idx.size - 1 and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _search_job(maps_path: str, cells_path: str, idx: np.ndarray, h_path: str | None, h_lo: int, h_hi: int,
                weight: float, diagonal: str):
    """Worker side: one ``astar_batch`` call on tasks ``idx`` (heuristic rows ``h_lo:h_hi`` of ``h_path``)."""
    live = {maps_path, cells_path, h_path}
    for stale in [p for p in _WORKER_MAPS if p not in live]:
        del _WORKER_MAPS[stale]  # files of a finished run: drop the mapping so the main process can delete it
    sel = _rows(idx)
    maps = _open_mapped(maps_path)[sel]
    cells = _open_mapped(cells_path)[sel]
    heur = None if h_path is None else _open_mapped(h_path)[h_lo:h_hi]
    r = astar_batch(maps, cells[:, 0], cells[:, 1], heuristics=heur, weight=weight, diagonal=diagonal)
    return r.cost, r.expansions, r.generated, r.found


def _warm() -> int:
    # Load the compiled kernels from numba's disk cache before any timing starts.
    astar_batch(np.zeros((1, 2, 2), bool), np.zeros((1, 2), np.int64), np.ones((1, 2), np.int64))
    return os.getpid()


def _scratch_dir(nbytes: int) -> str:
    # tmpfs when it has room (memory speed); else the temp folder, where the page cache serves the reads.
    shm = "/dev/shm"
    if os.path.isdir(shm):
        try:
            if shutil.disk_usage(shm).free > 4 * nbytes + (256 << 20):
                return tempfile.mkdtemp(prefix="upathfinder-eval-", dir=shm)
        except OSError:
            pass
    return tempfile.mkdtemp(prefix="upathfinder-eval-")


class _SearchPool:
    """Chunks of ``astar_batch`` calls, in this process (1 worker) or in spawned worker processes."""

    def __init__(self, suite: Suite, workers: int):
        self.suite = suite
        self.workers = int(workers)
        self.diagonal = suite.diagonal
        self._pool = None
        self._dir = None
        self._hbuf = None
        self._hcount = 0
        if self.workers == 1:
            _warm()  # the first kernel call loads it from numba's cache: not part of any planner's time
        else:
            try:
                self._start()
            except BaseException:
                self.close()
                raise

    def _start(self) -> None:
        n, h, w = self.suite.maps.shape
        self._dir = _scratch_dir(n * h * w * 9)
        self.maps_path = os.path.join(self._dir, "maps.npy")
        self.cells_path = os.path.join(self._dir, "cells.npy")
        np.save(self.maps_path, self.suite.maps)
        np.save(self.cells_path, np.stack([self.suite.starts, self.suite.goals], axis=1))
        # spawn, not fork: the parent may hold torch/OpenMP threads, which fork does not copy safely
        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"))
        for f in [self._pool.submit(_warm) for _ in range(self.workers)]:
            f.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._hbuf = None
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def __enter__(self) -> _SearchPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _heuristic_file(self, h: np.ndarray) -> tuple[str, int]:
        """Copy a block of heuristic maps into the shared file (grown, under a new name, when too small)."""
        m = h.shape[0]
        if self._hbuf is None or self._hbuf[1].shape[0] < m:
            self._hcount += 1
            path = os.path.join(self._dir, f"heur{self._hcount}.npy")
            buf = np.lib.format.open_memmap(path, mode="w+", dtype=np.float64, shape=(m, *h.shape[1:]))
            if self._hbuf is not None:
                with contextlib.suppress(OSError):  # Windows keeps mapped files; close() removes the folder
                    os.unlink(self._hbuf[0])  # workers drop their mapping of it on their next job
            self._hbuf = (path, buf)
        self._hbuf[1][:m] = h
        return self._hbuf[0], m

    def search(self, idx: np.ndarray, heuristics: np.ndarray | None, weight: float,
               out: dict[str, np.ndarray], pos: np.ndarray, on_chunk: Callable[[int], None]) -> None:
        """Solve tasks ``idx`` (heuristic row i for task idx[i]); write results at rows ``pos`` of ``out``."""
        m = idx.size
        chunk = max(64, min(1024, math.ceil(m / (4 * self.workers))))
        spans = [(a, min(a + chunk, m)) for a in range(0, m, chunk)]

        def store(span, res):
            rows = pos[span[0]:span[1]]
            for key, arr in zip(("cost", "expansions", "generated", "found"), res, strict=True):
                out[key][rows] = arr
            on_chunk(span[1] - span[0])

        if self._pool is None:
            s = self.suite
            for a, b in spans:
                sel = _rows(idx[a:b])
                h = None if heuristics is None else heuristics[a:b]
                r = astar_batch(s.maps[sel], s.starts[sel], s.goals[sel], heuristics=h, weight=weight,
                                diagonal=self.diagonal)
                store((a, b), (r.cost, r.expansions, r.generated, r.found))
            return
        h_path = None
        if heuristics is not None:
            h_path, _ = self._heuristic_file(heuristics)
        futures = {self._pool.submit(_search_job, self.maps_path, self.cells_path, idx[a:b], h_path, a, b,
                                     weight, self.diagonal): (a, b) for a, b in spans}
        try:
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    store(futures[f], f.result())
        except BaseException:
            for f in futures:
                f.cancel()
            raise


# ----------------------------------------------------------------------------------------------- results


@dataclass
class PlannerRun:
    """One planner over a set of tasks: per-task arrays (task order of the run) and the timing split.

    Attributes:
        name: key (the name as given).
        weight: WA* weight.
        learned: a network predicted the heuristic.
        cost, expansions, generated, found: per-task results (cost inf when not found).
        predict_s: heuristic phase seconds (network incl. tensor preparation; 0 for octile planners).
        search_s: search phase seconds (wall, all workers).
        batch_size: prediction batch size.
        device: where the heuristic phase ran.
        weights: weights name of a learned planner, else None.
    """

    name: str
    weight: float
    learned: bool
    cost: np.ndarray
    expansions: np.ndarray
    generated: np.ndarray
    found: np.ndarray
    predict_s: float = 0.0
    search_s: float = 0.0
    batch_size: int = 32
    device: str = "cpu"
    weights: str | None = None

    @property
    def runtime_s(self) -> float:
        """predict_s + search_s."""
        return self.predict_s + self.search_s


def _pct(x: float | None, digits: int = 2) -> str:
    return "n/a" if x is None else f"{100.0 * x:.{digits}f}"


def _pm(mean: float | None, std: float | None) -> str:
    return "n/a" if mean is None else f"{_pct(mean)} ± {_pct(std)}"


@dataclass
class EvalResult:
    """The outcome of :func:`evaluate`: per-task arrays of every run and their aggregates.

    Attributes:
        suite: the evaluated suite (after ``per_topology``).
        suite_path: where it came from (``<memory>`` for an in-memory Suite).
        names: the requested planner keys, in order (the baseline is among them only if requested).
        runs: every run by key, the ``astar`` baseline always included.
        kept: bool (N,): tasks that enter the metrics.
        batch_size, workers, device: settings of the run.
        date: UTC time the run finished.
    """

    suite: Suite
    suite_path: str
    names: list[str]
    runs: dict[str, PlannerRun]
    kept: np.ndarray
    batch_size: int
    workers: int
    device: str
    device_label: str = "cpu"
    date: str = ""
    baseline: str = "astar"
    _summary: dict = field(default_factory=dict, repr=False)

    # per-task values over the kept tasks (the order of the suite)
    @property
    def topology(self) -> np.ndarray:
        """Topology of each kept task."""
        return self.suite.topology[self.kept]

    @property
    def topologies(self) -> tuple[str, ...]:
        """Topologies with at least one kept task, in suite order."""
        present = set(self.topology.tolist())
        return tuple(t for t in self.suite.topologies if t in present)

    def ratios(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(cost ratio, expansions ratio, optimal, found) per kept task; ratios NaN where not found.

        Example:
            >>> g = np.zeros((1, 8, 8), bool); g[0, :7, 4] = True  # a wall: A* needs more than h_oct
            >>> st, go = np.array([[0, 0]]), np.array([[0, 7]])
            >>> s = Suite(g, st, go, np.array(["a"]), astar_batch(g, st, go).cost)
            >>> evaluate(s, ["astar"], workers=1, progress=False).ratios("astar")[0].tolist()
            [1.0]
        """
        run, base = self.runs[name], self.runs[self.baseline]
        k = self.kept
        cr, er, opt = task_ratios(run.cost[k], run.expansions[k], run.found[k], base.cost[k],
                                  base.expansions[k])
        return cr, er, opt, run.found[k]

    def summary(self, name: str) -> dict:
        """``{"all": {...}, "per_topology": {topology: {...}}}`` as in the JSON (runtime only in ``all``)."""
        if name not in self._summary:
            cr, er, opt, found = self.ratios(name)
            run = self.runs[name]
            overall = aggregate(cr, er, opt, found)
            overall.update(runtime_s=run.runtime_s, predict_s=run.predict_s, search_s=run.search_s)
            topo = self.topology
            per = {t: aggregate(cr[topo == t], er[topo == t], opt[topo == t], found[topo == t])
                   for t in self.topologies}
            self._summary[name] = {"all": overall, "per_topology": per}
        return self._summary[name]

    def to_json(self) -> dict:
        """The ``upathfinder eval --json`` object (ratios as fractions, 1.0 = same as A*).

        Example:
            >>> g = np.zeros((1, 8, 8), bool); g[0, :7, 4] = True  # a wall: A* needs more than h_oct
            >>> st, go = np.array([[0, 0]]), np.array([[0, 7]])
            >>> s = Suite(g, st, go, np.array(["a"]), astar_batch(g, st, go).cost)
            >>> j = evaluate(s, ["wastar:2"], workers=1, progress=False).to_json()
            >>> j["suite"]["kept"], sorted(j["planners"]["wastar:2"])
            (1, ['all', 'per_topology'])
        """
        s = self.suite
        out = {
            "suite": {"path": self.suite_path, "n": len(s), "kept": int(np.count_nonzero(self.kept)),
                      "diagonal": s.diagonal},
            "planners": {name: self.summary(name) for name in self.names},
            "suite_info": {"seed": s.seed, "generator_version": s.generator_version, "shape": list(s.shape),
                           "topologies": list(s.topologies),
                           "dropped": int(len(s) - np.count_nonzero(self.kept))},
            "planner_info": {name: {"weight": r.weight, "learned": r.learned, "weights": r.weights,
                                    "device": r.device, "batch_size": r.batch_size}
                             for name, r in self.runs.items() if name in self.names},
            "baseline": {"name": self.baseline, "requested": self.baseline in self.names,
                         "runtime_s": self.runs[self.baseline].runtime_s},
            "device": self.device_label,
            "batch_size": self.batch_size,
            "workers": self.workers,
            "machine": machine_info(),
            "date": self.date,
        }
        return out

    def write_json(self, path: str | os.PathLike) -> Path:
        """Write :meth:`to_json` atomically (NaN never appears: missing values are ``null``)."""
        return atomic_write_text(path, json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n")

    def _rows(self) -> list[list[str]]:
        rows = []
        for name in self.names:
            a = self.summary(name)["all"]
            rows.append([name, str(a["n"]), _pct(a["optimal_found"]),
                         _pm(a["cost_ratio_mean"], a["cost_ratio_std"]),
                         _pm(a["exp_ratio_mean"], a["exp_ratio_std"]), str(a["failures"]),
                         f"{a['runtime_s']:.3f}", f"{a['predict_s']:.3f}", f"{a['search_s']:.3f}"])
        return rows

    _HEAD = ["planner", "n", "optimal found, %", "cost ratio, %", "expansions ratio, %", "failures",
             "runtime, s", "predict, s", "search, s"]
    _TOPO_HEAD = ["topology", "planner", "n", "optimal found, %", "cost ratio, %", "expansions ratio, %",
                  "failures"]

    def _topo_rows(self) -> list[list[str]]:
        rows = []
        for t in self.topologies:
            for name in self.names:
                a = self.summary(name)["per_topology"][t]
                rows.append([t, name, str(a["n"]), _pct(a["optimal_found"]),
                             _pm(a["cost_ratio_mean"], a["cost_ratio_std"]),
                             _pm(a["exp_ratio_mean"], a["exp_ratio_std"]), str(a["failures"])])
        return rows

    def _header_line(self) -> str:
        k = int(np.count_nonzero(self.kept))
        return (f"suite {self.suite_path}: {len(self.suite)} tasks, {k} kept, {self.suite.shape[0]}x"
                f"{self.suite.shape[1]}, diagonal {self.suite.diagonal}; device {self.device_label}, "
                f"batch {self.batch_size}, {self.workers} search worker(s); ratios vs A* in % (100 = A*)")

    def table(self, per_topology: bool = False) -> str:
        """The paper-style table as plain text (percentages; mean ± std), optionally the per-topology one.

        Example:
            >>> g = np.zeros((1, 8, 8), bool); g[0, :7, 4] = True  # a wall: A* needs more than h_oct
            >>> st, go = np.array([[0, 0]]), np.array([[0, 7]])
            >>> s = Suite(g, st, go, np.array(["a"]), astar_batch(g, st, go).cost)
            >>> evaluate(s, ["astar"], workers=1, progress=False).table().splitlines()[3].split()[:3]
            ['astar', '1', '100.00']
        """
        text = self._header_line() + "\n" + _text_table(self._HEAD, self._rows())
        if per_topology:
            text += "\n\nper topology\n" + _text_table(self._TOPO_HEAD, self._topo_rows())
        return text

    def markdown(self) -> str:
        """The overall and per-topology tables in Markdown."""
        return (f"{self._header_line()}\n\n{_md_table(self._HEAD, self._rows())}\n\n### Per topology\n\n"
                f"{_md_table(self._TOPO_HEAD, self._topo_rows())}\n")

    def write_markdown(self, path: str | os.PathLike) -> Path:
        """Write :meth:`markdown` atomically."""
        return atomic_write_text(path, self.markdown())


def _text_table(head: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) if i < 2 and not c[:1].isdigit() else c.rjust(w)
                       for i, (c, w) in enumerate(zip(r, widths, strict=True))) for r in [head, *rows]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _md_table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------- running


def _check_int(value: object, name: str, lo: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise InputError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def _parse_planners(planners: Sequence[str | Planner] | str | Planner, device: str,
                    fast: bool) -> list[Planner]:
    if isinstance(planners, str | Planner):
        planners = [planners]
    out: list[Planner] = []
    seen: set[str] = set()
    for p in planners:
        planner = p if isinstance(p, Planner) else get_planner(str(p), device=device, fast=fast)
        if planner.name in seen:
            continue  # the same key twice would only run twice
        if planner.name == "astar" and not _is_baseline(planner):
            raise InputError("planner name 'astar' is reserved for the A* baseline; name yours differently")
        seen.add(planner.name)
        out.append(planner)
    if not out:
        raise InputError("no planner given (e.g. --planner astar --planner wastar:2)")
    return out


def _is_baseline(p: Planner) -> bool:
    return type(p) is AStarPlanner and p.weight == 1.0


class Evaluator:
    """A suite with its worker pool, ready to run planners on all or some of its tasks (used by the report).

    Example:
        >>> s = Suite(np.zeros((2, 8, 8), bool), np.zeros((2, 2), np.int64), np.full((2, 2), 7),
        ...           np.array(["a", "b"]), np.full(2, 7 * 2 ** 0.5))
        >>> with Evaluator(s, workers=1, show_progress=False) as ev:
        ...     ev.run(get_planner("astar")).expansions.tolist()
        [7, 7]
    """

    def __init__(self, suite: Suite, *, workers: int | None = None, show_progress: bool = True):
        self.suite = suite
        self.workers = default_workers() if workers is None else _check_int(workers, "workers")
        self.show_progress = show_progress
        self._warm: dict[int, Planner] = {}
        self._pool = _SearchPool(suite, self.workers)

    def close(self) -> None:
        """Stop the workers and delete the shared files."""
        self._pool.close()

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def run(self, planner: Planner, indices: np.ndarray | None = None, *, batch_size: int = 32,
            desc: str | None = None) -> PlannerRun:
        """Run one planner on tasks ``indices`` (default all), timing the heuristic and search phases."""
        s = self.suite
        idx = np.arange(len(s), dtype=np.int64) if indices is None else np.asarray(indices, dtype=np.int64)
        m = idx.size
        out = {"cost": np.full(m, np.inf), "expansions": np.zeros(m, np.int64),
               "generated": np.zeros(m, np.int64), "found": np.zeros(m, bool)}
        needs_h = type(planner).heuristics is not Planner.heuristics
        device = getattr(planner, "device", "cpu") if planner.learned else "cpu"
        bar = _progress(total=m, desc=desc or planner.name, unit="task",
                        disable=None if self.show_progress else True)
        predict_s = search_s = 0.0
        try:
            if m == 0:
                pass
            elif not needs_h:
                t0 = time.perf_counter()
                self._pool.search(idx, None, planner.weight, out, np.arange(m), bar.update)
                search_s = time.perf_counter() - t0
            else:
                if id(planner) not in self._warm:  # once per planner: model load, device init (untimed)
                    first = idx[:1]
                    planner.heuristics(s.maps[first], s.goals[first], s.diagonal, batch_size)
                    self._warm[id(planner)] = planner  # holding it keeps the id from being reused
                h, w = s.shape
                block = max(1, min(_BLOCK_TASKS, _BLOCK_BYTES // (h * w * 8)))
                block = batch_size * max(1, math.ceil(block / batch_size))
                for a in range(0, m, block):
                    sel = idx[a:a + block]
                    t0 = time.perf_counter()
                    heur = planner.heuristics(s.maps[sel], s.goals[sel], s.diagonal, batch_size)
                    t1 = time.perf_counter()
                    if heur is not None and np.shape(heur) != (sel.size, h, w):
                        raise InputError(f"planner {planner.name!r}: heuristics have shape {np.shape(heur)}, "
                                         f"expected {(sel.size, h, w)}")
                    predict_s += t1 - t0
                    self._pool.search(sel, heur, planner.weight, out, np.arange(a, a + sel.size), bar.update)
                    search_s += time.perf_counter() - t1
                    del heur
        finally:
            bar.close()
        weights = planner.weights if isinstance(planner, LearnedPlanner) else None
        return PlannerRun(planner.name, float(planner.weight), bool(planner.learned), out["cost"],
                          out["expansions"], out["generated"], out["found"], predict_s, search_s,
                          int(batch_size), device, weights)


def prepare_planners(planners: Sequence[str | Planner] | str | Planner, *, device: str = "cpu",
                     fast: bool = False) -> list[Planner]:
    """Parse planner names and load every learned planner's model now (so a missing file fails early).

    Raises:
        InputError: unknown planner name, bad device, CUDA requested but absent.
        WeightsError: missing or damaged weights.

    Example:
        >>> [p.name for p in prepare_planners(["astar", "wastar:2"])]
        ['astar', 'wastar:2']
    """
    if not isinstance(device, str) or not _DEVICE_RE.match(device):
        raise InputError(f"device must be cpu, cuda or cuda:N, got {device!r}")
    out = _parse_planners(planners, device, fast)
    learned = [p for p in out if isinstance(p, LearnedPlanner)]
    if learned:
        from upathfinder.nn.infer import resolve_device

        resolve_device(device)
        for p in learned:
            _ = p.model
    return out


def evaluate(suite: Suite | str | os.PathLike, planners: Sequence[str | Planner] | str, *,
             batch_size: int = 32, workers: int | None = None, device: str = "cpu", progress: bool = True,
             per_topology: int | None = None, fast: bool = False) -> EvalResult:
    """Run planners over a suite and compare each with A* task by task.

    Args:
        suite: a :class:`Suite`, ``"upf64"``/``"upf128"``, or a suite ``.npz`` path.
        planners: names (``astar``, ``wastar:W``, ``upath[:WEIGHTS]``, ``transpath``, ``oracle``) or Planner
            objects (keyed by ``.name``). ``astar`` runs as the baseline even when not listed.
        batch_size: network batch size (>= 1).
        workers: search processes (default: every usable core). Results do not depend on it.
        device: ``cpu`` or ``cuda[:N]`` for the network.
        progress: draw a progress bar per planner on stderr.
        per_topology: evaluate only the first N tasks of each topology.
        fast: bf16 inference.

    Returns:
        EvalResult with per-task arrays (``.runs``, ``.ratios(name)``), ``.to_json()``, ``.table()``.

    Raises:
        InputError: bad batch size, workers, device or planner name. FormatError: bad suite file.
        WeightsError: missing or damaged weights.

    Example:
        >>> g = np.zeros((2, 8, 8), bool); g[:, :7, 4] = True  # a wall: A* needs more than h_oct
        >>> st, go = np.array([[0, 0], [2, 1]]), np.array([[0, 7], [1, 6]])
        >>> s = Suite(g, st, go, np.array(["a", "b"]), astar_batch(g, st, go).cost)
        >>> r = evaluate(s, ["wastar:2"], workers=1, progress=False)
        >>> r.summary("wastar:2")["all"]["optimal_found"], list(r.to_json()["planners"])
        (1.0, ['wastar:2'])
    """
    batch_size = _check_int(batch_size, "batch size (--batch-size)")
    if workers is not None:
        workers = _check_int(workers, "workers (--workers)")
    if per_topology is not None:
        per_topology = _check_int(per_topology, "per-topology (--per-topology)")
    plist = prepare_planners(planners, device=device, fast=fast)
    s, where = resolve_suite(suite, per_topology)
    with Evaluator(s, workers=workers, show_progress=progress) as ev:
        return run_planners(ev, plist, batch_size=batch_size, device=device, suite_path=where)


def run_planners(ev: Evaluator, planners: Sequence[Planner], *, batch_size: int = 32, device: str = "cpu",
                 suite_path: str | None = None) -> EvalResult:
    """Run prepared planners (see :func:`prepare_planners`) on every task of ``ev.suite``, A* baseline first.

    Example:
        >>> g = np.zeros((1, 8, 8), bool); g[0, :7, 4] = True
        >>> st, go = np.array([[0, 0]]), np.array([[0, 7]])
        >>> with Evaluator(Suite(g, st, go, np.array(["a"]), astar_batch(g, st, go).cost), workers=1,
        ...                show_progress=False) as ev:
        ...     run_planners(ev, prepare_planners(["oracle"])).summary("oracle")["all"]["optimal_found"]
        1.0
    """
    s = ev.suite
    names = [p.name for p in planners]
    baseline = next((p for p in planners if p.name == "astar" and _is_baseline(p)), None)
    runs: dict[str, PlannerRun] = {"astar": ev.run(baseline or AStarPlanner("astar"), batch_size=batch_size)}
    for p in planners:
        if p is not baseline:
            runs[p.name] = ev.run(p, batch_size=batch_size)
    base_run = runs["astar"]
    kept = keep_mask(s.starts, s.goals, base_run.cost, base_run.found)
    label = _device_label(device) if any(p.learned for p in planners) else "cpu (no network)"
    date = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    where = suite_path or s.source or "<memory>"
    return EvalResult(s, where, names, runs, kept, batch_size, ev.workers, device, label, date)
