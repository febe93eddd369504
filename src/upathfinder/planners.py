"""Planners: one interface over the core A*. Every planner is A* with some heuristic and weight.

``get_planner(name)`` understands ``astar``, ``wastar:W``, ``upath[:WEIGHTS]``, ``transpath``, ``oracle``;
``HeuristicPlanner`` wraps any heuristic a user computes in Python. All of them search with the same core
A* (same tie rule), so their expansions are directly comparable.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from upathfinder.core.astar import BatchResult, astar, astar_batch, check_heuristic, check_weight
from upathfinder.core.dijkstra import CF_FLOOR, dijkstra_batch
from upathfinder.core.grid import Diagonal, check_cell, check_grid
from upathfinder.core.result import SearchResult
from upathfinder.errors import InputError

__all__ = ["Planner", "AStarPlanner", "OraclePlanner", "LearnedPlanner", "HeuristicPlanner", "get_planner",
           "PLANNER_HELP", "octile_batch"]

PLANNER_HELP = "astar | wastar:W | upath[:WEIGHTS] | transpath | oracle"


def octile_batch(shape: tuple[int, int], goals: np.ndarray) -> np.ndarray:
    """Octile maps (N, H, W) for N goals."""
    h, w = shape
    dr = np.abs(np.arange(h)[None, :, None] - goals[:, 0, None, None]).astype(np.float64)
    dc = np.abs(np.arange(w)[None, None, :] - goals[:, 1, None, None]).astype(np.float64)
    lo = np.minimum(dr, dc)
    return np.sqrt(2.0) * lo + (np.maximum(dr, dc) - lo)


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

    def heuristics(self, grids: np.ndarray, goals: np.ndarray, diagonal: Diagonal | str,
                   batch_size: int = 32) -> np.ndarray | None:
        """Per-task heuristic maps (N, H, W) for these tasks, or None for the built-in octile."""
        return None

    def solve_batch(self, grids: np.ndarray, starts: np.ndarray, goals: np.ndarray,
                    diagonal: Diagonal | str = Diagonal.SQUEEZE, heuristics: np.ndarray | None = None,
                    batch_size: int = 32) -> BatchResult:
        """Solve N tasks; ``heuristics`` may be passed when already computed (so timing can split them)."""
        if heuristics is None:
            heuristics = self.heuristics(grids, goals, diagonal, batch_size)
        return astar_batch(grids, starts, goals, heuristics=heuristics, weight=self.weight, diagonal=diagonal)

    def plan(self, grid: np.ndarray, start: Sequence[int], goal: Sequence[int],
             diagonal: Diagonal | str = Diagonal.SQUEEZE) -> SearchResult:
        """Solve one task and return the full result (path, closed set)."""
        return self.plan_timed(grid, start, goal, diagonal)[0]

    def plan_timed(self, grid: np.ndarray, start: Sequence[int], goal: Sequence[int],
                   diagonal: Diagonal | str = Diagonal.SQUEEZE) -> tuple[SearchResult, float, float]:
        """``plan`` plus its two phases' wall times: ``(result, predict_s, search_s)``.

        ``predict_s`` is the heuristic phase (the network for learned planners, h* for ``oracle``, ~0 for
        octile); loading a model is not in it (``warm_up`` runs before the clock starts).

        Example:
            >>> import numpy as np
            >>> r, predict_s, search_s = AStarPlanner("astar").plan_timed(np.zeros((4, 4), bool), (0, 0), (3, 3))
            >>> r.expansions, predict_s < 1.0
            (3, True)
        """
        grid = check_grid(grid)
        check_cell(grid, start, "start")
        check_cell(grid, goal, "goal")
        self.warm_up()
        t0 = time.perf_counter()
        h = self.heuristics(grid[None], np.array([goal], dtype=np.int64), diagonal, 1)
        t1 = time.perf_counter()
        r = astar(grid, start, goal, heuristic=None if h is None else h[0], weight=self.weight,
                  diagonal=diagonal)
        return r, t1 - t0, time.perf_counter() - t1

    def warm_up(self) -> None:
        """Load whatever the planner needs before its first prediction (weights); nothing for octile planners."""


@dataclass
class AStarPlanner(Planner):
    """A* (weight 1) or Weighted A* with the octile heuristic."""


@dataclass
class OraclePlanner(Planner):
    """A* guided by the exact h*: the lower limit of expansions for this tie rule."""

    def heuristics(self, grids, goals, diagonal, batch_size=32):
        return dijkstra_batch(grids, goals, diagonal)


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
    _model: object = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self.learned = True

    def warm_up(self) -> None:
        """Load the weights now (so that the first ``plan_timed`` measures prediction, not loading)."""
        _ = self.model

    @property
    def model(self):
        if self._model is None:
            from upathfinder.nn.weights import load_model

            self._model = load_model(self.weights, device=self.device)
        return self._model

    def predict(self, grids: np.ndarray, goals: np.ndarray, batch_size: int = 32) -> np.ndarray:
        """cf maps (N, H, W). Maps whose sides are not multiples of 2**stages are padded at the bottom/right
        with obstacles (the outside of a map is a wall) and the prediction is cropped back."""
        from upathfinder.nn.infer import predict_cf

        m = 2 ** self.model.config.stages
        h, w = grids.shape[1:]
        ph, pw = -h % m, -w % m
        if ph or pw:
            grids = np.pad(grids, ((0, 0), (0, ph), (0, pw)), constant_values=True)
        cf = predict_cf(self.model, grids, goals, batch_size=batch_size, device=self.device, fast=self.fast)
        return cf[:, :h, :w]

    def heuristics(self, grids, goals, diagonal, batch_size=32):
        grids3 = grids if grids.ndim == 3 else grids[None]
        cf = self.predict(grids3, goals, batch_size)
        return octile_batch(grids3.shape[1:], goals) / np.maximum(cf.astype(np.float64), CF_FLOOR)


def get_planner(name: str, *, device: str = "cpu", fast: bool = False) -> Planner:
    """Build a planner from its command-line name.

    Args:
        name: ``astar``, ``wastar:W``, ``upath`` (shipped default), ``upath:PATH_OR_NAME``, ``transpath``,
            ``oracle``.
        device: device for learned planners.
        fast: bf16 inference for learned planners.

    Example:
        >>> get_planner("wastar:2").weight
        2.0
    """
    kind, _, arg = name.partition(":")
    kind = kind.strip().lower()
    if kind == "astar" and not arg:
        return AStarPlanner(name)
    if kind == "wastar":
        if not arg:
            raise InputError(f"planner {name!r}: give a weight, e.g. wastar:2")
        try:
            w = float(arg)
        except ValueError:
            raise InputError(f"planner {name!r}: weight {arg!r} is not a number") from None
        if w < 1:
            raise InputError(f"planner {name!r}: weight must be >= 1")
        return AStarPlanner(name, check_weight(w))
    if kind == "oracle" and not arg:
        return OraclePlanner(name)
    if kind == "transpath" and not arg:
        return LearnedPlanner(name, weights="transpath", device=device, fast=fast)
    if kind == "upath":
        return LearnedPlanner(name, weights=arg or "upath", device=device, fast=fast)
    raise InputError(f"unknown planner {name!r} (expected {PLANNER_HELP})")


