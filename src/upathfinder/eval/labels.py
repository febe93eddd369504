"""Report vocabulary: planner labels, the WA* weights of the frontier, crossovers and the frontier gap."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["planner_label", "expansion_note", "notes_for", "EXPANSION_NOTES", "crossover",
            "frontier_gap", "verdict", "verdict_text", "DEFAULT_BATCH_SIZES",
           "FRONTIER_WEIGHTS",
           "TABLE_WEIGHTS", "EXPECTED_UPATH", "ABLATION"]


DEFAULT_BATCH_SIZES = (1, 5, 10, 50, 100, 500)
#: WA* weights of the frontier curve; TABLE_WEIGHTS are also rows of Table 1.
FRONTIER_WEIGHTS = (1.1, 1.2, 1.3, 1.5, 2.0, 5.0, 10.0)
TABLE_WEIGHTS = (2.0, 5.0, 10.0)
#: The UPath models this package ships, the default first (reported as missing when absent).
EXPECTED_UPATH = ("upath-beta-figures-64-noskip-nomask", "upath-beta-figures-64-asym", "upath-beta-figures-64",
                  "upath-uniform-64", "upath-beta-64", "upath-beta-64-noskip",
                  "upath-beta-64-noskip-nomask")
ABLATION = (("upath-beta-64", "skip connections, masked loss"),
            ("upath-beta-64-noskip", "no skip connections, masked loss"),
            ("upath-beta-64-noskip-nomask", "no skip connections, plain MSE (no mask)"))
_DATA_LABELS = {"uniform": "Uniform", "beta": "Beta", "figures": "Fig", "salt": "Salt"}
_MOD_LABELS = {"noskip": "no skips", "nomask": "no mask", "gate": "skip gate", "ft": "finetuned",
               "asym": "asymmetric L2"}


def _wname(w: float) -> str:
    return f"wastar:{w:g}"


#: What a planner's expansions count where they are not A*'s cell expansions: printed under every table that
#: shows them, and such a planner is no point on an expansions axis (the WA* frontier, J(lambda)).
EXPANSION_NOTES = {
    "jps": "JPS (jump point search) counts jump points expanded, not cells: its expansions ratio does not compare "
           "with A*'s or any other planner's (its costs and runtime do).",
    "flowfield": "The flow field's expansions are the cells its backward Dijkstra settled (every cell that reaches "
                 "the goal; one search per task here, shared by every start of a goal in `plan_many`): work, not "
                 "guidance, so its expansions ratio is no point on the WA* frontier.",
}


def expansion_note(name: str) -> str | None:
    """The note for a planner key whose expansions are not cell expansions (``jps``, ``flowfield``), else None.

    Example:
        >>> expansion_note("jps")[:31], expansion_note("astar")
        ('JPS (jump point search) counts ', None)
    """
    return EXPANSION_NOTES.get(name.partition(":")[0].strip().lower())


def notes_for(names: Sequence[str]) -> str:
    """The expansion notes of these planners, one paragraph each ("" when none applies)."""
    return "\n\n".join(dict.fromkeys(n for n in map(expansion_note, names) if n))


def planner_label(name: str) -> str:
    """Display name of a planner key.

    Example:
        >>> [planner_label(n) for n in ["astar", "wastar:2", "upath:upath-beta-figures-64", "transpath"]]
        ['A*', 'WA* (w=2)', 'UPath (Beta+Fig)', 'TransPath']
    """
    kind, _, arg = name.partition(":")
    kind = kind.lower()
    if kind == "astar" and not arg:
        return "A*"
    if kind == "wastar":
        try:
            return f"WA* (w={float(arg):g})"
        except ValueError:
            return name
    if kind == "transpath" and not arg:
        return "TransPath"
    if kind == "oracle" and not arg:
        return "Oracle (h*)"
    if kind == "jps" and not arg:
        return "JPS"
    if kind == "flowfield" and not arg:
        return "Flow field"
    if kind == "upath":
        if not arg or arg == "upath":
            return "UPath"
        stem = Path(arg).name.removesuffix(".safetensors")
        if not stem.startswith("upath-"):
            return f"UPath ({stem})"
        data, mods, size = [], [], None
        for tok in stem[len("upath-"):].split("-"):
            if tok.isdigit() and size is None:
                size = tok
            elif size is None:
                data.append(_DATA_LABELS.get(tok, tok))
            else:
                mods.append(_MOD_LABELS.get(tok, tok))
        inner = "+".join(data) + "".join(f", {m}" for m in mods)
        return f"UPath ({inner})" if inner else "UPath"
    return name


def crossover(cost_l: float, exp_l: float, cost_w: float, exp_w: float) -> tuple[str, float | None]:
    """Where WA* overtakes a learned planner in J(lambda) = (1 - lambda) cost ratio + lambda exp ratio.

    Returns:
        ``("below", x)``: the learned planner has the lower J for lambda < x (WA* overtakes at x);
        ``("above", x)``: the learned planner is better for lambda > x; ``("never", None)``: the learned
        planner is better for every lambda in [0, 1]; ``("always", None)``: WA* is at least as good for every
        lambda; ``("tie", None)``: equal everywhere.

    Example:
        >>> kind, lam = crossover(1.0, 0.5, 1.1, 0.2)  # WA*: 10 % longer paths, 30 points fewer expansions
        >>> kind, round(lam, 6)
        ('below', 0.25)
        >>> crossover(1.0, 0.2, 1.1, 0.3)
        ('never', None)
    """
    d0, d1 = cost_w - cost_l, exp_w - exp_l  # J_wastar - J_learned at lambda = 0 and 1
    if d0 == 0 and d1 == 0:
        return "tie", None
    if d0 > 0 and d1 > 0:
        return "never", None
    if d0 <= 0 and d1 <= 0:
        return "always", None
    lam = d0 / (d0 - d1)
    return ("below", float(lam)) if d0 > 0 else ("above", float(lam))


def _fmt_cross(kind: str, lam: float | None) -> str:
    if lam is None:
        return kind
    return f"λ < {lam:.2f}" if kind == "below" else f"λ > {lam:.2f}"


def frontier_gap(curve: Sequence[tuple[float, float]], x: float) -> float | None:
    """The y of the piecewise-linear WA* curve at expansions ratio ``x`` (None outside its range).

    Args:
        curve: ``(expansions ratio, y)`` points of A* and the WA* weights.
        x: a planner's expansions ratio.

    Example:
        >>> frontier_gap([(1.0, 1.0), (0.5, 0.4)], 0.75)
        0.7
    """
    pts = sorted(curve)
    xs = np.array([p[0] for p in pts])
    ys = np.array([p[1] for p in pts])
    if x < xs[0] - 1e-12 or x > xs[-1] + 1e-12:
        return None
    return float(np.interp(x, xs, ys))


def verdict(point: dict, frontier: list[tuple[float, dict]]) -> dict:
    """Where a planner's (expansions, optimal found, cost) point lies against the WA* curve.

    The one rule of the report's frontier table, the training probe and ``scripts/milestone.py``.

    Args:
        point: a planner's aggregate (``exp_ratio_mean``, ``optimal_found``, ``cost_ratio_mean``).
        frontier: ``(weight, aggregate)`` of A* and the WA* weights.

    Returns:
        ``{"wastar_optimal_found", "wastar_cost_ratio", "above_optimal", "above_cost", "above"}``; the curve
        values are None (and ``above`` False) when the expansions ratio is outside the curve's range.

    Example:
        >>> curve = [(1.0, {"exp_ratio_mean": 1.0, "optimal_found": 1.0, "cost_ratio_mean": 1.0}),
        ...          (2.0, {"exp_ratio_mean": 0.5, "optimal_found": 0.2, "cost_ratio_mean": 1.1})]
        >>> verdict({"exp_ratio_mean": 0.75, "optimal_found": 0.9, "cost_ratio_mean": 1.01}, curve)["above"]
        True
    """
    x = point["exp_ratio_mean"]
    y_opt = frontier_gap([(a["exp_ratio_mean"], a["optimal_found"]) for _, a in frontier], x)
    y_cost = frontier_gap([(a["exp_ratio_mean"], a["cost_ratio_mean"]) for _, a in frontier], x)
    if y_opt is None or y_cost is None:
        return {"wastar_optimal_found": None, "wastar_cost_ratio": None, "above_optimal": False,
                "above_cost": False, "above": False}
    ao = point["optimal_found"] > y_opt
    ac = point["cost_ratio_mean"] < y_cost
    return {"wastar_optimal_found": y_opt, "wastar_cost_ratio": y_cost, "above_optimal": bool(ao),
            "above_cost": bool(ac), "above": bool(ao and ac)}


def verdict_text(v: dict) -> str:
    """The report's words for a :func:`verdict` inside the curve's range.

    Example:
        >>> verdict_text({"above_optimal": False, "above_cost": True})
        'above on cost ratio only'
    """
    return {(True, True): "above on both", (True, False): "above on optimal found only",
            (False, True): "above on cost ratio only", (False, False): "below on both"}[
        (bool(v["above_optimal"]), bool(v["above_cost"]))]
