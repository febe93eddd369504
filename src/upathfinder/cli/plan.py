"""``upathfinder plan``: solve one task on a Moving AI map."""

from __future__ import annotations

import argparse
import json
import sys

from upathfinder.cli.common import add_diagonal, cell

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan one path on a .map file",
                       description="Plan one path on a Moving AI .map file and print the result: planner, "
                                   "cost, path length, expansions, generated, and the wall time of the "
                                   "prediction (heuristic) and search phases. --json prints one object with "
                                   "the keys planner, found, cost (null when not found), expansions, "
                                   "generated, predict_s, search_s, path ([[row, col], ...]). Loading "
                                   "weights is not timed.")
    p.add_argument("map", help="Moving AI .map file")
    p.add_argument("--start", type=cell, required=True, help="start cell ROW,COL")
    p.add_argument("--goal", type=cell, required=True, help="goal cell ROW,COL")
    p.add_argument("--planner", default="astar",
                   help="astar | wastar:W | upath[:WEIGHTS] | transpath | oracle (default astar); W >= 1, "
                        "WEIGHTS = a shipped name or a .safetensors path")
    add_diagonal(p)
    p.add_argument("--json", action="store_true", help="print one JSON object to stdout")
    p.add_argument("--png", help="write a picture: expanded cells (magenta), path (green), start and goal")
    p.add_argument("--device", default="cpu", help="device for learned planners (cpu | cuda)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from upathfinder.io.movingai import read_map
    from upathfinder.planners import get_planner

    grid = read_map(args.map)
    planner = get_planner(args.planner, device=args.device)
    result, predict_s, search_s = planner.plan_timed(grid, args.start, args.goal, diagonal=args.diagonal)
    if args.png:
        from upathfinder.viz import save_search_png

        save_search_png(args.png, grid, result, args.start, args.goal,
                        title=f"{args.planner}: cost {result.cost:.3f}, {result.expansions} expansions")
    if args.json:
        json.dump(result.to_json(args.planner, predict_s, search_s), sys.stdout)
        sys.stdout.write("\n")
        return 0
    timing = f"predict {predict_s:.3f} s, search {search_s:.3f} s"
    if result.found:
        print(f"{args.planner}: found, cost {result.cost:.6f}, {len(result.path)} cells, "
              f"{result.expansions} expansions, {result.generated} generated; {timing}")
    else:
        print(f"{args.planner}: no path ({result.expansions} expansions); {timing}")
    return 0
