"""Bounded and focal planners in an evaluation: one prediction per guide, and the equal-bound comparison.

A guided planner (``bounded:B``, ``focal:B``; :class:`~upathfinder.planners.GuidedPlanner`) needs the guide's
heuristic only, whatever its bound, and the network's prediction depends only on (map, goal). So planners that
share a guide are run together, block by block: the guide predicts a block once (timed as ``predict_s`` of
every planner of the group, since that is what each of them would cost alone) and every planner searches it
(its own ``search_s``). The search runs in this process: it is the core's compiled search, as fast as A*'s, and
the network dominates the time.

The equal-bound comparison runs, for every B in :data:`BOUNDS`, WA* with w = B, ``bounded:B`` and ``focal:B``
with one guide (the shipped default model): three planners that all guarantee cost <= B * optimum.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from upathfinder.eval.evaluate import _BLOCK_BYTES, _BLOCK_TASKS, Evaluator
from upathfinder.eval.labels import _wname
from upathfinder.eval.results import EvalResult, PlannerRun, _pct
from upathfinder.planners import (
    FOCAL_DEFAULT_KEY,
    AStarPlanner,
    BoundedPlanner,
    FocalPlanner,
    GuidedPlanner,
    LearnedPlanner,
    Planner,
)
from upathfinder.progress import PhaseBars

__all__ = ["BOUNDS", "run_shared", "share_guides", "equal_bound", "section"]

#: The bounds of the equal-bound comparison.
BOUNDS = (1.01, 1.02, 1.05, 1.1, 1.2, 1.5, 2.0)
#: Relative slack of the "max cost ratio <= B" check (float summation order only).
_BOUND_SLACK = 1e-9
_KEY_TEXT = {"h": "the guide's h", "gh": "g + the guide's h"}


def _guide_key(guide: Planner) -> tuple:
    if isinstance(guide, LearnedPlanner):
        return ("learned", str(guide.weights), guide.device, bool(guide.fast))
    return ("object", id(guide))


def share_guides(planners: Sequence[Planner]) -> None:
    """Make guided planners whose guides are the same model share one guide object (one model load).

    Example:
        >>> from upathfinder.planners import get_planner
        >>> ps = [get_planner("bounded:1.1"), get_planner("focal:1.1")]
        >>> share_guides(ps); ps[0].guide is ps[1].guide
        True
    """
    first: dict[tuple, Planner] = {}
    for p in planners:
        if isinstance(p, GuidedPlanner):
            p.guide = first.setdefault(_guide_key(p.guide), p.guide)


def run_shared(ev: Evaluator, planners: Sequence[GuidedPlanner], indices: np.ndarray | None = None, *,
               batch_size: int = 32) -> dict[str, PlannerRun]:
    """Run guided planners on tasks ``indices`` (default all), one guide prediction per group of planners.

    Returns:
        ``{name: PlannerRun}``; ``predict_s`` is the group's prediction time, ``search_s`` each planner's own.

    Example:
        >>> from upathfinder.io.suite import Suite
        >>> from upathfinder.planners import get_planner
        >>> s = Suite(np.zeros((2, 8, 8), bool), np.zeros((2, 2), np.int64), np.full((2, 2), 7),
        ...           np.array(["a", "b"]), np.full(2, 7 * 2 ** 0.5))
        >>> guide = get_planner("oracle")
        >>> ps = [BoundedPlanner("b", bound=1.5, guide=guide), FocalPlanner("f", bound=1.5, guide=guide)]
        >>> with Evaluator(s, workers=1, show_progress=False) as ev:
        ...     sorted((k, r.expansions.tolist()) for k, r in run_shared(ev, ps).items())
        [('b', [7, 7]), ('f', [7, 7])]
    """
    s = ev.suite
    idx = np.arange(len(s), dtype=np.int64) if indices is None else np.asarray(indices, dtype=np.int64)
    m = idx.size
    groups: dict[int, list[GuidedPlanner]] = {}
    for p in planners:
        groups.setdefault(id(p.guide), []).append(p)
    h, w = s.shape
    block = max(1, min(_BLOCK_TASKS, _BLOCK_BYTES // (h * w * 8)))
    block = batch_size * max(1, math.ceil(block / batch_size))
    runs: dict[str, PlannerRun] = {}
    for group in groups.values():
        lead = group[0]
        out = {p.name: {"cost": np.full(m, np.inf), "expansions": np.zeros(m, np.int64),
                        "generated": np.zeros(m, np.int64), "found": np.zeros(m, bool)} for p in group}
        search_s = dict.fromkeys(out, 0.0)
        predict_s = 0.0
        desc = lead.name if len(group) == 1 else f"{lead.name} +{len(group) - 1} sharing its guide"
        bars = PhaseBars(desc, m, m * len(group), predict=lead.learned,
                         disable=None if ev.show_progress else True)
        try:
            if m and id(lead.guide) not in ev._warm:  # model load, device init: untimed, as in Evaluator.run
                one = idx[:1]
                h1 = lead.heuristics(s.maps[one], s.goals[one], s.diagonal, batch_size)
                for p in group:  # loads the kernels from numba's cache here (workers load their own)
                    p.search_batch(s.maps[one], s.starts[one], s.goals[one], h1, s.diagonal)
                ev._warm[id(lead.guide)] = lead.guide
            for a in range(0, m, block):
                sel = idx[a:a + block]
                maps, starts, goals = s.maps[sel], s.starts[sel], s.goals[sel]
                t0 = time.perf_counter()
                with bars.predicting():
                    heur = lead.heuristics(maps, goals, s.diagonal, batch_size)
                predict_s += time.perf_counter() - t0
                bars.predicted(a + sel.size)
                for p in group:
                    t1 = time.perf_counter()
                    r = p.search_batch(maps, starts, goals, heur, s.diagonal)
                    search_s[p.name] += time.perf_counter() - t1
                    o = out[p.name]
                    o["cost"][a:a + sel.size], o["expansions"][a:a + sel.size] = r.cost, r.expansions
                    o["generated"][a:a + sel.size], o["found"][a:a + sel.size] = r.generated, r.found
                    bars.searched(sel.size)
        finally:
            bars.close()
        guide = lead.guide
        device = getattr(guide, "device", "cpu") if lead.learned else "cpu"
        weights = guide.weights if isinstance(guide, LearnedPlanner) else None
        for p in group:
            o = out[p.name]
            runs[p.name] = PlannerRun(p.name, 1.0, bool(p.learned), o["cost"], o["expansions"], o["generated"],
                                      o["found"], predict_s, search_s[p.name], int(batch_size), device, weights)
    return runs


def _names(bound: float, weights: str | None) -> tuple[str, str, str]:
    tail = "" if weights in (None, "upath") else f":{weights}"
    return _wname(bound), f"bounded:{bound:g}{tail}", f"focal:{bound:g}{tail}"


def equal_bound(ev: Evaluator, result: EvalResult, guide: Planner, *, bounds: Sequence[float] = BOUNDS,
                batch_size: int = 32) -> dict:
    """Run WA* (w = B), ``bounded:B`` and ``focal:B`` for every B; add the runs to ``result`` (names too).

    The guide predicts once for all 2 x len(bounds) guided planners. Returns the section's numbers (also
    written to ``eval.json`` under ``report.equal_bound``), including the time the section took.

    Example:
        >>> from upathfinder.eval.evaluate import run_planners, prepare_planners
        >>> from upathfinder.examples import wall_suite
        >>> s = wall_suite()
        >>> with Evaluator(s, workers=1, show_progress=False) as ev:
        ...     r = run_planners(ev, prepare_planners(["astar"]))
        ...     eb = equal_bound(ev, r, AStarPlanner("guide"), bounds=[1.5])
        >>> eb["rows"][0]["within_bound"]
        True
    """
    t0 = time.perf_counter()
    weights = guide.weights if isinstance(guide, LearnedPlanner) else None
    names = [_names(float(b), weights) for b in bounds]
    for b, (wa, _, _) in zip(bounds, names, strict=True):
        if wa not in result.runs:
            result.runs[wa] = ev.run(AStarPlanner(wa, float(b)), batch_size=batch_size)
    guided: list[GuidedPlanner] = []
    for b, (_, bn, fn) in zip(bounds, names, strict=True):
        guided += [BoundedPlanner(bn, bound=float(b), guide=guide), FocalPlanner(fn, bound=float(b), guide=guide)]
    t1 = time.perf_counter()
    runs = run_shared(ev, guided, batch_size=batch_size)
    shared_s = time.perf_counter() - t1
    result.runs.update(runs)
    for trio in names:
        result.names += [n for n in trio if n not in result.names]
    rows = []
    for b, trio in zip(bounds, names, strict=True):
        for kind, name in zip(("WA*", "bounded", "focal"), trio, strict=True):
            a = result.summary(name)["all"]
            cmax = a["cost_ratio_max"]
            rows.append({"bound": float(b), "planner": kind, "name": name, "exp_ratio": a["exp_ratio_mean"],
                         "optimal_found": a["optimal_found"], "cost_ratio_mean": a["cost_ratio_mean"],
                         "cost_ratio_max": cmax, "failures": a["failures"],
                         "within_bound": cmax is None or cmax <= float(b) * (1 + _BOUND_SLACK),
                         "search_s": result.runs[name].search_s})
    predict = next(iter(runs.values())).predict_s if runs else 0.0
    return {"bounds": [float(b) for b in bounds], "guide": weights or guide.name, "rows": rows,
            "predict_s": predict, "guided_s": shared_s, "section_s": time.perf_counter() - t0}


def _winners(rows: list[dict]) -> dict[float, str]:
    best: dict[float, tuple[float, str]] = {}
    for r in rows:
        if r["exp_ratio"] is None:
            continue
        cur = best.get(r["bound"])
        if cur is None or r["exp_ratio"] < cur[0]:
            best[r["bound"]] = (r["exp_ratio"], r["planner"])
    return {b: name for b, (_, name) in best.items()}


def _figure(path: str | os.PathLike, data: dict) -> None:
    from upathfinder.eval.figures import _plt, _save

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for kind, style in (("WA*", "o-"), ("bounded", "s-"), ("focal", "^-")):
        # x = B - 1 on a log axis: the bounds that matter most (1.01, 1.02, 1.05) would crowd a B axis
        pts = [(r["bound"] - 1.0, 100 * r["exp_ratio"]) for r in data["rows"]
               if r["planner"] == kind and r["exp_ratio"] is not None and r["bound"] > 1.0]
        if pts:
            ax.plot(*zip(*pts, strict=True), style, label=kind)
    ax.set_xscale("log")
    ticks = [b for b in data["bounds"] if b > 1.0]
    ax.set_xticks([b - 1.0 for b in ticks], [f"{b:g}" for b in ticks])
    ax.minorticks_off()
    ax.set_xlabel("guaranteed bound B (cost <= B x optimum; axis: log of B - 1)")
    ax.set_ylabel("expansions ratio, % of A*")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"Equal bound: WA* (w = B) vs guide {data['guide']}")
    _save(fig, path)
    plt.close(fig)


def section(data: dict | None, out: Path, note: str | None = None) -> str:
    """The report's equal-bound section (Markdown) and its figure ``equal_bound.png``."""
    lines = ["## Equal bound: WA*, bounded and focal search", ""]
    if data is None:
        lines.append(note or "Not run: no guide model.")
        return "\n".join(lines)
    _figure(out / "equal_bound.png", data)
    win = _winners(data["rows"])
    ok = all(r["within_bound"] for r in data["rows"])
    lines += [f"Three planners that all guarantee cost <= B x optimum, at the same B: WA* with w = B (octile), "
              f"`bounded:B` (A* with h_B = min(max(h, h_oct), B h_oct), re-opening) and `focal:B` (OPEN on "
              f"g + h_oct, FOCAL = f <= B f_min ordered by {_KEY_TEXT[FOCAL_DEFAULT_KEY]}), guided by "
              f"`{data['guide']}`. The "
              f"guide predicted once for all {2 * len(data['bounds'])} guided runs "
              f"({data['predict_s']:.1f} s); the whole section took {data['section_s']:.1f} s.", "",
              "![equal bound](equal_bound.png)", "",
              "| B | planner | expansions ratio, % | optimal found, % | cost ratio mean, % | cost ratio max, % "
              "| failures | search, s |", "|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        mark = " **(lowest)**" if win.get(r["bound"]) == r["planner"] else ""
        lines.append(f"| {r['bound']:g} | {r['planner']}{mark} | {_pct(r['exp_ratio'])} | "
                     f"{_pct(r['optimal_found'])} | {_pct(r['cost_ratio_mean'], 3)} | "
                     f"{_pct(r['cost_ratio_max'], 3)} | {r['failures']} | {r['search_s']:.3f} |")
    by: dict[str, list[str]] = {}
    for b, name in win.items():
        by.setdefault(name, []).append(f"{b:g}")
    verdict = "; ".join(f"{name} expands fewest at B = {', '.join(bs)}" for name, bs in by.items())
    lines += ["", f"Who wins where (fewest expansions at the same bound): {verdict}.",
              "The maximum observed cost ratio is "
              + ("within B on every row." if ok else "**above B on some row (a bug: the bound is a guarantee)**.")]
    return "\n".join(lines)
