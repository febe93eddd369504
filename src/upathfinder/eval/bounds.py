"""The equal-bound experiment of the report: WA* (w = B), ``bounded:B`` and ``focal:B`` at the same bounds.

For every B in :data:`BOUNDS` it runs WA* with w = B, ``bounded:B`` and ``focal:B`` with one guide (the shipped
default model): three planners that all guarantee cost <= B * optimum. The guided planners share the guide's
heuristic, so :meth:`~upathfinder.eval.evaluate.Evaluator.run_many` predicts once for all of them.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path

from upathfinder.eval.evaluate import Evaluator
from upathfinder.eval.results import EvalResult, _pct
from upathfinder.planners import (
    FOCAL_DEFAULT_KEY,
    AStarPlanner,
    BoundedPlanner,
    FocalPlanner,
    GuidedPlanner,
    LearnedPlanner,
    Planner,
    PlannerSpec,
)

__all__ = ["BOUNDS", "equal_bound", "section"]

#: The bounds of the equal-bound comparison.
BOUNDS = (1.01, 1.02, 1.05, 1.1, 1.2, 1.5, 2.0)
#: Relative slack of the "max cost ratio <= B" check (float summation order only).
_BOUND_SLACK = 1e-9
_KEY_TEXT = {"h": "the guide's h", "gh": "g + the guide's h"}


def _names(bound: float, weights: str | None) -> tuple[str, str, str]:
    w = None if weights in (None, "upath") else weights
    return tuple(str(PlannerSpec(kind, bound, w if kind != "wastar" else None))
                 for kind in ("wastar", "bounded", "focal"))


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
    runs = ev.run_many(guided, batch_size=batch_size)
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
