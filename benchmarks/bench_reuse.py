"""Per-goal reuse: amortized cost per query of ``plan_many`` (one prediction per goal) for 1 to 1000 starts.

Usage: .venv/bin/python benchmarks/bench_reuse.py [--planner upath --planner focal:1.05] [--no-write]

The network's prediction depends only on (map, goal), so k starts to one goal cost one prediction and k
searches. For k in 1, 10, 100, 1000 random starts (cells that reach the goal, seed 0) on one 64x64 UPF map and
the 512x512 Moving AI map AR0011SR, the prediction (``prepare``) and the k searches (full results: paths and
closed sets) are timed; per query = (prediction + k searches) / k, against prediction + one search without
reuse (what ``plan`` costs per query).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import stamp, write_section  # noqa: E402

import upathfinder  # noqa: E402
from upathfinder.planners import get_planner  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
COUNTS = (1, 10, 100, 1000)


def maps() -> list[tuple[str, np.ndarray, tuple[int, int]]]:
    from upathfinder.eval.evaluate import resolve_suite

    s, _ = resolve_suite("upf64", per_topology=1)
    i = int(np.flatnonzero(s.topology == "street")[0])
    out = [(f"UPF-64 street task {i} (64x64)", s.maps[i], tuple(int(v) for v in s.goals[i]))]
    raw = ROOT.parent / "shared" / "data" / "movingai_bg512" / "raw" / "AR0011SR.map"
    grid = upathfinder.read_map(raw)
    scen = upathfinder.read_scen(str(raw) + ".scen")
    out.append(("Moving AI bg512 AR0011SR (512x512)", grid, tuple(scen[-1].goal)))
    return out


def starts_for(grid: np.ndarray, goal: tuple[int, int], k: int) -> list[tuple[int, int]]:
    reach = np.argwhere(np.isfinite(upathfinder.dijkstra(grid, goal)))
    rng = np.random.default_rng(0)
    return [tuple(int(v) for v in c) for c in reach[rng.choice(len(reach), k, replace=len(reach) < k)]]


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--planner", action="append", dest="planners")
    ap.add_argument("--repeat", type=int, default=3, help="timed repeats (best kept); k = 1000 runs once")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1: stable on a shared CPU)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    names = args.planners or ["upath", "focal:1.05"]
    planners = [get_planner(n) for n in names]
    lines = ["## Per-goal reuse (`benchmarks/bench_reuse.py`)", "", stamp(), "",
             "`planner.prepare(grid, goal)` (the prediction, once per goal) and `PreparedGoal.plan(start)` for k "
             "starts (full results: path, closed set); per query = (prediction + k searches) / k, next to a "
             f"query without reuse (prediction + one search). Best of {args.repeat} runs (k = 1000: one run); "
             f"CPU inference with {args.threads} torch thread(s); the CPU was shared with a training run, so "
             "compare within a row.", "",
             "| map | planner | k starts | prediction, s | k searches, s | per query, ms | without reuse, ms "
             "| speed-up | mean expansions |", "|---|---|---|---|---|---|---|---|---|"]
    for label, grid, goal in maps():
        starts = starts_for(grid, goal, max(COUNTS))
        for p in planners:
            p.plan_many(grid, goal, starts[:1])  # model load and numba cache, outside the timing
            prep_s, pg = best_of(lambda p=p, grid=grid, goal=goal: p.prepare(grid, goal), args.repeat)
            for k in COUNTS:
                sub = starts[:k]
                search_s, res = best_of(lambda pg=pg, sub=sub: [pg.plan(st) for st in sub],
                                        1 if k >= 1000 else args.repeat)
                per = (prep_s + search_s) / k
                alone = prep_s + search_s / k
                lines.append(f"| {label} | `{p.name}` | {k} | {prep_s:.3f} | {search_s:.3f} | {per * 1e3:.2f} | "
                             f"{alone * 1e3:.2f} | {alone / per:.1f}x | {np.mean([r.expansions for r in res]):.0f} |")
                print(lines[-1], flush=True)
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section("reuse", text)


if __name__ == "__main__":
    main()
