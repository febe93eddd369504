"""Cross-checks of a suite against the evaluation's own A* run: a suite that disagrees is refused, not scored.

The A* baseline runs on every task anyway (every ratio is against it), so comparing its cost with the cost the
suite stores costs nothing and catches a damaged or hand-edited file, a suite built under another diagonal rule,
and tasks whose goal cannot be reached -- each of which would otherwise be scored silently (a wrong stored cost
can make a planner look 100% optimal; an unreachable task would just be dropped).
"""

from __future__ import annotations

import numpy as np

from upathfinder.errors import FormatError
from upathfinder.io.suite import Suite
from upathfinder.tasks import OCTILE_MARGIN

__all__ = ["COST_RTOL", "check_suite"]

#: Relative tolerance between the stored cost and the A* cost (both exact up to float summation order).
COST_RTOL = 1e-6


def _task(suite: Suite, j: int) -> str:
    s, g = suite.starts[j], suite.goals[j]
    return (f"task {j} (topology {suite.topology[j]}, start ({s[0]}, {s[1]}), goal ({g[0]}, {g[1]}), "
            f"{suite.moves})")


def check_suite(suite: Suite, base_cost: np.ndarray, base_found: np.ndarray, kept: np.ndarray,
                where: str) -> None:
    """Refuse a suite whose stored costs disagree with A*, that has unreachable tasks, or that keeps none.

    Args:
        suite: the evaluated suite (its ``cost`` is the stored optimal cost).
        base_cost: A* cost per task, under the suite's diagonal rule.
        base_found: whether A* found a path, per task.
        kept: the tasks that enter the metrics (:func:`upathfinder.scoring.keep_mask`).
        where: the suite's file (or ``<memory>``), for the message.

    Raises:
        FormatError: naming the first task that disagrees and how many do, or why no task is kept.

    Example:
        >>> g = np.zeros((1, 4, 4), bool); st, go = np.array([[0, 0]]), np.array([[0, 3]])
        >>> s = Suite(g, st, go, np.array(["a"]), np.array([2.5]))
        >>> check_suite(s, np.array([3.0]), np.array([True]), np.array([False]), "s.npz")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        upathfinder.errors.FormatError: s.npz: task 0 (...): stored cost 2.5 but A* finds 3; 1 of 1 tasks disagree ...
    """
    stored = np.asarray(suite.cost, dtype=np.float64)
    cost = np.asarray(base_cost, dtype=np.float64)
    found = np.asarray(base_found, dtype=bool)
    n = len(suite)
    unreachable = np.flatnonzero(~found)
    if unreachable.size:
        j = int(unreachable[0])
        raise FormatError(f"{where}: {_task(suite, j)}: the goal cannot be reached, but the suite stores cost "
                          f"{stored[j]:.6g}; {unreachable.size} of {n} tasks are unreachable")
    with np.errstate(invalid="ignore"):
        off = np.abs(cost - stored) > COST_RTOL * np.maximum(np.abs(cost), np.abs(stored))
    bad = np.flatnonzero(off)
    if bad.size:
        j = int(bad[0])
        raise FormatError(f"{where}: {_task(suite, j)}: stored cost {stored[j]:.10g} but A* finds {cost[j]:.10g}; "
                          f"{bad.size} of {n} tasks disagree (wrong costs, or built under another move rule?)")
    if not np.any(kept):
        trivial = int(np.count_nonzero(np.all(suite.starts == suite.goals, axis=1)))
        moves = suite.moves
        short = int(np.count_nonzero(cost < OCTILE_MARGIN * moves.distance(suite.starts, suite.goals))) - trivial
        raise FormatError(f"{where}: no task to evaluate: of {n} tasks, {trivial} have start == goal and "
                          f"{max(short, 0)} cost less than {OCTILE_MARGIN} x the {moves.heuristic_name} distance "
                          "(the keep rule)")
