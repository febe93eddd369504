"""Per-task wall time of the planners as a user calls them (``plan_timed``: heuristic + search, warmed, each query
the first to its goal), against A*'s, on the native-size sets (``gen``, ``scen``, ``bg512``, ``street1024``).

Usage: python experiments/coarse_native/wall.py [SET ...]
"""

from __future__ import annotations

import sys
import time

import numpy as np

sys.path.insert(0, "experiments/coarse_native")
import probe  # noqa: E402

import upathfinder  # noqa: E402
from upathfinder.core import coarse as C  # noqa: E402


def main() -> None:
    names = ["astar", "coarse", "upath"]
    for name in sys.argv[1:] or ["gen", "scen"]:
        tasks, rule = probe.load(name)
        planners = {n: upathfinder.get_planner(n) for n in names}
        for p in planners.values():
            p.warm_up(rule)
        wall = {n: 0.0 for n in names}
        exp = {n: 0 for n in names}
        opt = {n: 0 for n in names}
        for _, g, s, t in tasks:
            base = None
            for n, p in planners.items():
                C._goal_states.key = None
                t0 = time.perf_counter()
                r, _, _ = p.plan_timed(g, s, t, rule)
                wall[n] += time.perf_counter() - t0
                exp[n] += r.expansions
                base = r.cost if n == "astar" else base
                opt[n] += abs(r.cost - base) <= 1e-9 * max(1.0, base)
        k = len(tasks)
        print(f"{name}: {k} tasks; " + "; ".join(
            f"{n} {1e3 * wall[n] / k:.2f} ms ({wall[n] / wall['astar']:.2f}x A*), {100 * exp[n] / exp['astar']:.1f}% "
            f"exp, {100 * opt[n] / k:.1f}% opt" for n in names), flush=True)


if __name__ == "__main__":
    main()
