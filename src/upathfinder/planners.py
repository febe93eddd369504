"""Planners: one interface over the core searches (same tie rule, same counting, comparable expansions).

``get_planner(name)`` understands ``astar``, ``wastar:W``, ``upath[:WEIGHTS]``, ``transpath``, ``oracle``
(A* with some heuristic and weight), ``jps`` (jump point search: its expansions count jump points),
``flowfield`` (one backward Dijkstra per goal, every start descends it) and
``bounded:B[:WEIGHTS]``, ``focal:B[:WEIGHTS]`` (a learned guide with a guaranteed cost <= B * optimum, see
:mod:`upathfinder.core.focal`); ``HeuristicPlanner`` wraps any heuristic a user computes in Python.
``planner.prepare(grid, goal)`` computes the heuristic of one goal once (the network sees only the map and the
goal), and ``plan_many(grid, goal, starts)`` reuses it for many starts.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from upathfinder.core.astar import BatchResult, astar, astar_batch, check_heuristic, check_weight
from upathfinder.core.dijkstra import CF_FLOOR, dijkstra_batch
from upathfinder.core.flowfield import descend, descend_batch
from upathfinder.core.focal import bounded_astar, bounded_batch, check_bound, focal_batch, focal_search
from upathfinder.core.grid import Diagonal, check_cell, check_connectivity, check_grid, octile_batch
from upathfinder.core.jps import check_jps, jps, jps_batch
from upathfinder.core.result import SearchResult
from upathfinder.errors import InputError

__all__ = ["Planner", "AStarPlanner", "OraclePlanner", "LearnedPlanner", "HeuristicPlanner", "GuidedPlanner",
           "BoundedPlanner", "FocalPlanner", "JPSPlanner",
           "FlowFieldPlanner", "PreparedGoal", "get_planner", "PLANNER_HELP", "FOCAL_DEFAULT_KEY",
           "octile_batch"]

PLANNER_HELP = ("astar | wastar:W | jps | flowfield | upath[:WEIGHTS] | transpath | oracle | bounded:B[:WEIGHTS] | "
                "focal:B[:WEIGHTS] | focal-h:B[:WEIGHTS] | focal-gh:B[:WEIGHTS]")
#: FOCAL order of ``focal:B``: g + the learned h. Measured on UPF-64 (docs/benchmarks.md, bench_bounds.py):
#: fewer expansions than ordering by h alone at every bound, and more optimal paths (h alone is greedy inside
#: the bound and drifts to its edge). ``focal-h:B`` keeps the other order.
FOCAL_DEFAULT_KEY = "gh"
_WARM: set[type] = set()  # planner classes whose compiled search this process has loaded


@dataclass
class Planner:
    """Base planner: A* with ``weight`` and the heuristic given by ``heuristics`` (None = octile).

    Attributes:
        name: the name it was built from (as given on the command line).
        weight: WA* weight.
        learned: True when a network predicts the heuristic (timed separately as ``predict_s``).
    """

    name: str
    weight: float = 1.0
    learned: bool = field(default=False, init=False)
    #: The batch search the evaluation's workers run (``astar``: ``astar_batch`` with the heuristics; ``jps``).
    search_kind: ClassVar[str] = "astar"
    #: What ``SearchResult.expansions`` counts for this planner (``cells``; JPS: ``jump points``).
    expands: ClassVar[str] = "cells"
    #: Grid connectivities the planner searches (4: ``astar`` / ``wastar:W`` only, through the core ``astar``).
    connectivities: ClassVar[tuple[int, ...]] = (8,)

    def check_rules(self, diagonal: Diagonal | str, connectivity: int = 8) -> None:
        """Refuse a move rule this planner cannot search (one line), before any work.

        Example:
            >>> get_planner("upath").check_rules("squeeze", 4)  # doctest: +ELLIPSIS
            Traceback (most recent call last):
            ...
            upathfinder.errors.InputError: planner 'upath' searches 8-connected grids only (its network ...
        """
        Diagonal.parse(diagonal)
        if check_connectivity(connectivity) not in self.connectivities:
            why = " (its network models 8-connected costs)" if self.learned else ""
            raise InputError(f"planner {self.name!r} searches 8-connected grids only{why}; connectivity 4 is for "
                             "astar and wastar:W")

    def heuristics(self, grids: np.ndarray, goals: np.ndarray, diagonal: Diagonal | str,
                   batch_size: int = 32) -> np.ndarray | None:
        """Per-task heuristic maps (N, H, W) for these tasks, or None for the built-in octile."""
        return None

    def solve_batch(self, grids: np.ndarray, starts: np.ndarray, goals: np.ndarray,
                    diagonal: Diagonal | str = Diagonal.SQUEEZE, heuristics: np.ndarray | None = None,
                    batch_size: int = 32) -> BatchResult:
        """Solve N tasks; ``heuristics`` may be passed when already computed (so timing can split them).
        ``diagonal``: the move rule (default ``squeeze``, the API's rule; Moving AI's is ``nocut``:
        docs/ARCHITECTURE.md, "Diagonal rule")."""
        if heuristics is None:
            heuristics = self.heuristics(grids, goals, diagonal, batch_size)
        return self.search_batch(grids, starts, goals, heuristics, diagonal)

    def search_batch(self, grids: np.ndarray, starts: np.ndarray, goals: np.ndarray,
                     heuristics: np.ndarray | None, diagonal: Diagonal | str) -> BatchResult:
        """The search phase alone, on heuristics from :meth:`heuristics` (A* with this planner's weight)."""
        return astar_batch(grids, starts, goals, heuristics=heuristics, weight=self.weight, diagonal=diagonal)

    def search(self, grid: np.ndarray, start: Sequence[int], goal: Sequence[int], heuristic: np.ndarray | None,
               diagonal: Diagonal | str, record_order: bool = False) -> SearchResult:
        """One search with a heuristic map from :meth:`heuristics` (full result: path, closed set; the expansion
        order on request)."""
        return astar(grid, start, goal, heuristic=heuristic, weight=self.weight, diagonal=diagonal,
                     record_order=record_order)

    def prepare(self, grid: np.ndarray, goal: Sequence[int],
                diagonal: Diagonal | str = Diagonal.SQUEEZE) -> PreparedGoal:
        """Compute the heuristic of one (map, goal) once, for any number of starts; ``diagonal``: the move rule
        (default ``squeeze``, the API's rule; Moving AI's is ``nocut``: docs/ARCHITECTURE.md, "Diagonal rule").

        Example:
            >>> g = np.zeros((8, 8), bool)
            >>> pg = get_planner("astar").prepare(g, (7, 7))
            >>> [pg.plan(s).expansions for s in [(0, 0), (7, 0)]]
            [7, 7]
        """
        self.check_rules(diagonal)
        grid = check_grid(grid)
        t = check_cell(grid, goal, "goal")
        h = self.heuristics(grid[None], np.array([t], dtype=np.int64), diagonal, 1)
        return PreparedGoal(self, grid, t, Diagonal.parse(diagonal), None if h is None else h[0])

    def plan(self, grid: np.ndarray, start: Sequence[int], goal: Sequence[int],
             diagonal: Diagonal | str = Diagonal.SQUEEZE, record_order: bool = False) -> SearchResult:
        """Solve one task and return the full result (path, closed set; the expansion order on request);
        ``diagonal``: the move rule (default ``squeeze``, the API's rule; Moving AI's is ``nocut``:
        docs/ARCHITECTURE.md, "Diagonal rule")."""
        grid = check_grid(grid)
        check_cell(grid, start, "start")  # before the heuristic: a bad start must not cost a network call
        return self.prepare(grid, goal, diagonal).plan(start, record_order=record_order)

    def plan_timed(self, grid: np.ndarray, start: Sequence[int], goal: Sequence[int],
                   diagonal: Diagonal | str = Diagonal.SQUEEZE) -> tuple[SearchResult, float, float]:
        """``plan`` plus its two phases' wall times: ``(result, predict_s, search_s)``; ``diagonal`` as for
        ``plan`` (default ``squeeze``, the API's rule; Moving AI's is ``nocut``: docs/ARCHITECTURE.md, "Diagonal rule").

        ``predict_s`` is the heuristic phase (the network for learned planners, h* for ``oracle``, ~0 for
        octile); loading a model is not in it (``warm_up`` runs before the clock starts).

        Example:
            >>> import numpy as np
            >>> r, predict_s, search_s = AStarPlanner("astar").plan_timed(np.zeros((4, 4), bool), (0, 0), (3, 3))
            >>> r.expansions, predict_s < 1.0
            (3, True)
        """
        grid = check_grid(grid)
        check_cell(grid, start, "start")  # before the heuristic: a bad start must not cost a network call
        self.warm_up()
        t0 = time.perf_counter()
        prepared = self.prepare(grid, goal, diagonal)
        t1 = time.perf_counter()
        r = prepared.plan(start)
        return r, t1 - t0, time.perf_counter() - t1

    def warm_up(self) -> None:
        """Load what the planner needs before its first timed call: its compiled search (numba's disk cache,
        about a second on first use in a process; once per planner class) and, for learned planners, weights."""
        if type(self) not in _WARM:
            self.search(np.zeros((2, 2), bool), (0, 0), (1, 1), None, Diagonal.NOCUT)
            _WARM.add(type(self))

    def plan_many(self, grid: np.ndarray, goal: Sequence[int], starts: Sequence[Sequence[int]],
                  diagonal: Diagonal | str = Diagonal.SQUEEZE) -> list[SearchResult]:
        """Solve many starts to one goal with one heuristic computation (one network call); ``diagonal``: the
        move rule (default ``squeeze``, the API's rule; Moving AI's is ``nocut``: docs/ARCHITECTURE.md, "Diagonal
        rule").

        Example:
            >>> g = np.zeros((8, 8), bool)
            >>> [r.cost for r in get_planner("astar").plan_many(g, (0, 7), [(0, 0), (0, 5)])]
            [7.0, 2.0]
        """
        grid = check_grid(grid)
        for j, s in enumerate(starts):
            check_cell(grid, s, f"start {j}")
        prepared = self.prepare(grid, goal, diagonal)
        return [prepared.plan(s) for s in starts]


@dataclass(frozen=True)
class PreparedGoal:
    """A planner's heuristic for one (map, goal), ready for many starts (see :meth:`Planner.prepare`)."""

    planner: Planner
    grid: np.ndarray = field(repr=False)
    goal: tuple[int, int]
    diagonal: Diagonal
    heuristic: np.ndarray | None = field(repr=False)

    def plan(self, start: Sequence[int], record_order: bool = False) -> SearchResult:
        """Solve from ``start`` to the prepared goal (no heuristic computation)."""
        return self.planner.search(self.grid, start, self.goal, self.heuristic, self.diagonal,
                                   record_order=record_order)


@dataclass
class AStarPlanner(Planner):
    """A* (weight 1) or Weighted A* with the octile heuristic (Manhattan on a 4-connected grid)."""

    connectivities: ClassVar[tuple[int, ...]] = (4, 8)


@dataclass
class JPSPlanner(Planner):
    """Jump point search: optimal like A*, ``nocut`` only; its expansions are jump points (not comparable with
    A*'s cell expansions).

    Example:
        >>> p = get_planner("jps")
        >>> r = p.plan(np.zeros((8, 8), bool), (0, 0), (7, 7), diagonal="nocut")
        >>> round(r.cost, 4), len(r.path), r.expansions
        (9.8995, 8, 1)
    """

    search_kind: ClassVar[str] = "jps"
    expands: ClassVar[str] = "jump points"

    def check_rules(self, diagonal, connectivity=8):
        check_jps(diagonal)
        super().check_rules(diagonal, connectivity)

    def search_batch(self, grids, starts, goals, heuristics, diagonal):
        return jps_batch(grids, starts, goals, diagonal=diagonal)

    def search(self, grid, start, goal, heuristic, diagonal, record_order=False):
        return jps(grid, start, goal, diagonal=diagonal, record_order=record_order)


@dataclass
class OraclePlanner(Planner):
    """A* guided by the exact h*: the lower limit of expansions for this tie rule."""

    def heuristics(self, grids, goals, diagonal, batch_size=32):
        return dijkstra_batch(grids, goals, diagonal)


@dataclass
class FlowFieldPlanner(OraclePlanner):
    """The exact flow field: one backward Dijkstra from the goal (its heuristic phase, shared by every start of
    that goal through ``prepare`` / ``plan_many``), then each start descends it (optimal; the tie rule is in
    :mod:`upathfinder.core.flowfield`). Its expansions are the cells the backward search settled.

    Example:
        >>> p = get_planner("flowfield")
        >>> [round(r.cost, 3) for r in p.plan_many(np.zeros((8, 8), bool), (7, 7), [(0, 0), (7, 0), (7, 6)])]
        [9.899, 7.0, 1.0]
    """

    search_kind: ClassVar[str] = "descend"
    expands: ClassVar[str] = "cells settled by the backward search"

    def search_batch(self, grids, starts, goals, heuristics, diagonal):
        if heuristics is None:
            heuristics = self.heuristics(grids, goals, diagonal)
        return descend_batch(grids, heuristics, starts, goals, diagonal)

    def search(self, grid, start, goal, heuristic, diagonal, record_order=False):
        # a descent expands nothing in order: ``order`` stays None (the viewer draws the settled cells)
        if heuristic is None:
            heuristic = self.heuristics(grid[None], np.array([goal], dtype=np.int64), diagonal)[0]
        return descend(grid, heuristic, start, goal, diagonal)


@dataclass
class HeuristicPlanner(Planner):
    """A* with a heuristic you supply: a fixed per-cell array, or a function of the tasks.

    Give exactly one of:

    - ``heuristic``: float (H, W) array, the same for every task (for one map and one goal, e.g. an exact
      ``dijkstra`` or ``learned_heuristic`` result), or (N, H, W) for the N tasks of one ``solve_batch``
      call, in order (``evaluate`` asks for blocks of tasks: give it an (H, W) array or ``fn``);
    - ``fn(grids (N, H, W), goals (N, 2), diagonal name) -> (N, H, W)``, called on every block of tasks.

    Values must be >= 0 and not NaN; ``inf`` prunes a cell. ``weight`` is the WA* weight (default 1).

    Example:
        >>> import numpy as np
        >>> from upathfinder import dijkstra
        >>> g = np.zeros((4, 4), dtype=bool)
        >>> p = HeuristicPlanner("exact", heuristic=dijkstra(g, (3, 3)))
        >>> p.plan(g, (0, 0), (3, 3)).expansions
        3
    """

    fn: Callable[[np.ndarray, np.ndarray, str], np.ndarray] | None = None
    heuristic: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        if (self.fn is None) == (self.heuristic is None):
            raise InputError(f"HeuristicPlanner {self.name!r}: give exactly one of heuristic= (an array) "
                             "or fn= (a function)")
        if self.fn is not None and not callable(self.fn):
            raise InputError(f"HeuristicPlanner {self.name!r}: fn must be callable, got {type(self.fn).__name__}")
        if self.heuristic is not None:
            h = self.heuristic
            shape = h.shape if isinstance(h, np.ndarray) else ()
            if len(shape) not in (2, 3):
                raise InputError(f"HeuristicPlanner {self.name!r}: heuristic must be a numpy array (H, W) or "
                                 f"(N, H, W), got {type(h).__name__} {shape}")
            self.heuristic = check_heuristic(h, shape, f"HeuristicPlanner {self.name!r}: heuristic")

    def heuristics(self, grids, goals, diagonal, batch_size=32):
        if self.fn is not None:
            return np.asarray(self.fn(grids, goals, str(Diagonal.parse(diagonal).value)), dtype=np.float64)
        grids3 = grids if grids.ndim == 3 else grids[None]
        n, hw = grids3.shape[0], grids3.shape[1:]
        h = self.heuristic
        if h.shape[-2:] != hw or (h.ndim == 3 and h.shape[0] != n):
            raise InputError(f"HeuristicPlanner {self.name!r}: heuristic has shape {h.shape}, the tasks need "
                             f"{hw} or {(n, *hw)}")
        return np.broadcast_to(h, (n, *hw)) if h.ndim == 2 else h


@dataclass
class LearnedPlanner(Planner):
    """A* with h = h_oct / max(cf, 1e-9), cf predicted by a network (``upath`` or ``transpath``)."""

    weights: str = "upath"
    device: str = "cpu"
    fast: bool = False
    backend: str = "auto"
    _model: object = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self.learned = True

    def warm_up(self) -> None:
        """Load the weights and the search now (so that the first ``plan_timed`` measures prediction, not loading)."""
        _ = self.model
        super().warm_up()

    @property
    def model(self):
        if self._model is None:
            from upathfinder.nn.weights import load_model

            self._model = load_model(self.weights, device=self.device)
        return self._model

    def predict(self, grids: np.ndarray, goals: np.ndarray, batch_size: int = 32) -> np.ndarray:
        """cf maps (N, H, W) of any map size (``predict_cf`` pads with obstacles and crops back)."""
        from upathfinder.nn.infer import predict_cf

        return predict_cf(self.model, grids, goals, batch_size=batch_size, device=self.device, fast=self.fast,
                          backend=self.backend)

    def heuristics(self, grids, goals, diagonal, batch_size=32):
        grids3 = grids if grids.ndim == 3 else grids[None]
        cf = self.predict(grids3, goals, batch_size)
        return octile_batch(grids3.shape[1:], goals) / np.maximum(cf.astype(np.float64), CF_FLOOR)


@dataclass
class GuidedPlanner(Planner):
    """A learned (or any) ``guide`` heuristic searched with a guaranteed cost <= ``bound`` * optimum.

    The heuristic phase is the guide's (the network for a learned guide); the bound is applied in the
    search phase, so one prediction serves every bound (see :func:`upathfinder.eval.bounds.run_shared`).
    """

    bound: float = 1.0
    guide: Planner | None = None

    def __post_init__(self):
        if self.guide is None:
            raise InputError(f"planner {self.name!r}: a guide planner is required")
        self.bound = check_bound(self.bound)
        self.learned = bool(self.guide.learned)

    def warm_up(self) -> None:
        self.guide.warm_up()

    def heuristics(self, grids, goals, diagonal, batch_size=32):
        g3 = grids if grids.ndim == 3 else grids[None]
        h = self.guide.heuristics(g3, goals, diagonal, batch_size)
        return octile_batch(g3.shape[1:], np.asarray(goals)) if h is None else h


@dataclass
class BoundedPlanner(GuidedPlanner):
    """A* with h_B = min(max(h, h_oct), B * h_oct) and re-opening: cost <= B * optimum; B = 1 is A*."""

    def search_batch(self, grids, starts, goals, heuristics, diagonal):
        return bounded_batch(grids, starts, goals, heuristics, bound=self.bound, diagonal=diagonal)

    def search(self, grid, start, goal, heuristic, diagonal, record_order=False):
        return bounded_astar(grid, start, goal, heuristic, bound=self.bound, diagonal=diagonal,
                             record_order=record_order)


@dataclass
class FocalPlanner(GuidedPlanner):
    """Focal search: OPEN on g + h_oct, FOCAL (f <= B * f_min) ordered by ``key`` (``h`` or ``gh``)."""

    key: str = FOCAL_DEFAULT_KEY

    def search_batch(self, grids, starts, goals, heuristics, diagonal):
        return focal_batch(grids, starts, goals, heuristics, bound=self.bound, key=self.key, diagonal=diagonal)

    def search(self, grid, start, goal, heuristic, diagonal, record_order=False):
        # The focal kernel keeps no expansion order: the result's ``order`` stays None (the viewer then
        # draws the closed set without a replay).
        return focal_search(grid, start, goal, heuristic, bound=self.bound, key=self.key, diagonal=diagonal)


_GUIDED = {"bounded": (BoundedPlanner, {}), "focal": (FocalPlanner, {}), "focal-h": (FocalPlanner, {"key": "h"}),
           "focal-gh": (FocalPlanner, {"key": "gh"})}


def _number(name: str, text: str, what: str, example: str) -> float:
    """Parse the numeric argument of a planner name (one-line errors that name the planner)."""
    if not text.strip():
        raise InputError(f"planner {name!r}: give a {what}, e.g. {example}")
    try:
        x = float(text)
    except ValueError:
        raise InputError(f"planner {name!r}: {what} {text!r} is not a number") from None
    if not np.isfinite(x) or x < 1:
        raise InputError(f"planner {name!r}: {what} must be a finite number >= 1, got {text}")
    return x


def _learned(name: str, weights: str, device: str, fast: bool, backend: str) -> LearnedPlanner:
    return LearnedPlanner(name, weights=weights, device=device, fast=fast, backend=backend)


def get_planner(name: str, *, device: str = "cpu", fast: bool = False, backend: str = "auto") -> Planner:
    """Build a planner from its command-line name (the one place planner names are parsed).

    Args:
        name: ``astar``, ``wastar:W``, ``jps`` (jump point search, ``nocut`` only), ``flowfield``,
            ``upath`` (shipped default), ``upath:PATH_OR_NAME``, ``transpath``,
            ``oracle``, ``bounded:B[:WEIGHTS]``, ``focal:B[:WEIGHTS]`` (FOCAL ordered by
            :data:`FOCAL_DEFAULT_KEY`), ``focal-h:B[:WEIGHTS]`` / ``focal-gh:B[:WEIGHTS]`` (FOCAL ordered by
            h / by g + h). B >= 1; WEIGHTS as for ``upath`` (default: the shipped default model).
        device: device for learned planners.
        fast: bf16 inference for learned planners.
        backend: inference backend for learned planners (``auto``, ``torch``, ``torch-bf16``, ``onnxruntime``).

    Raises:
        InputError: unknown name, missing or non-numeric W or B, W or B below 1.

    Example:
        >>> get_planner("wastar:2").weight, get_planner("focal:1.05").bound
        (2.0, 1.05)
    """
    kind, _, arg = name.partition(":")
    kind = kind.strip().lower()
    if kind == "astar" and not arg:
        return AStarPlanner(name)
    if kind == "wastar":
        return AStarPlanner(name, check_weight(_number(name, arg, "weight", "wastar:2")))
    if kind == "oracle" and not arg:
        return OraclePlanner(name)
    if kind == "jps" and not arg:
        return JPSPlanner(name)
    if kind == "flowfield" and not arg:
        return FlowFieldPlanner(name)
    if kind == "transpath" and not arg:
        return _learned(name, "transpath", device, fast, backend)
    if kind == "upath":
        return _learned(name, arg or "upath", device, fast, backend)
    if kind in _GUIDED:
        cls, extra = _GUIDED[kind]
        text, _, weights = arg.partition(":")
        bound = _number(name, text, "bound", f"{kind}:1.05")
        guide = _learned(f"upath:{weights or 'upath'}", weights.strip() or "upath", device, fast, backend)
        return cls(name, bound=bound, guide=guide, **extra)
    raise InputError(f"unknown planner {name!r} (expected {PLANNER_HELP})")


