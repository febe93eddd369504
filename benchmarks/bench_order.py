"""Cost of recording the expansion order (for `upathfinder view`): the A* kernel of a base git revision against
this tree's kernel, both compiled in this one process and timed interleaved on the same tasks, plus
`astar(..., record_order=True)` against the default.

Usage: .venv/bin/python benchmarks/bench_order.py [--base e45e81a] [--tasks 1000] [--rounds 15] [--no-write]
Tasks: as `bench_core.py` (random 64x64 and 128x128 grids, density 0.3, far starts). Each round times every
variant once, in a rotating order, so load from other processes hits all of them alike; the table gives the
median round and the ratio of medians.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import stamp, write_section  # noqa: E402
from bench_core import far_tasks  # noqa: E402

import upathfinder  # noqa: E402
from upathfinder.core import _kernels as new_kernels  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def base_kernels(rev: str, tmp: Path):
    """The ``_kernels`` module as it was at ``rev`` (imported under its own name, so both coexist)."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:src/upathfinder/core/_kernels.py"],
                         capture_output=True, text=True, check=True).stdout
    path = tmp / "base_kernels.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("base_kernels", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def batch_runner(K, grids, starts, goals, extra=()):
    n, H, W = grids.shape
    blocked = np.ascontiguousarray(grids).view(np.uint8).reshape(n, H * W)
    out = [np.empty(n), np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.bool_)]
    bits = K.key_bits(H * W)

    def run():
        K.astar_batch_kernel(blocked, starts, goals, 0, np.zeros((1, 1)), 1.0, 0, False, H, W, bits, *out, *extra)
        return int(out[1].sum())
    return run


def single_runner(grids, starts, goals, record):
    tasks = [(grids[j], tuple(starts[j]), tuple(goals[j])) for j in range(len(grids))]

    def run():
        return sum(upathfinder.astar(g, s, t, record_order=record).expansions for g, s, t in tasks)
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--base", default="e45e81a", help="git revision before the order recording (default e45e81a)")
    ap.add_argument("--tasks", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    rows = []
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        old = base_kernels(args.base, Path(tmp))
        for size, n in ((64, args.tasks), (128, max(100, args.tasks // 4))):
            grids, starts, goals = far_tasks(size, n, 0.3, seed=size)
            variants = {"base kernel": batch_runner(old, grids, starts, goals),
                        # this tree's kernel takes the cost rows (None: unit costs) and the heuristic factor too
                        "this kernel": batch_runner(new_kernels, grids, starts, goals, (None, 1.0)),
                        "astar()": single_runner(grids, starts, goals, False),
                        "astar(record_order=True)": single_runner(grids, starts, goals, True)}
            counts = {name: fn() for name, fn in variants.items()}  # compile, and check they agree
            assert len(set(counts.values())) == 1, counts
            times = {name: [] for name in variants}
            names = list(variants)
            for r in range(args.rounds):
                for name in names[r % len(names):] + names[: r % len(names)]:
                    t0 = time.perf_counter()
                    variants[name]()
                    times[name].append(time.perf_counter() - t0)
            med = {name: float(np.median(t)) / n * 1e6 for name, t in times.items()}
            rows.append((size, n, counts["astar()"] / n, med))
    lines = ["## Expansion order recording (`benchmarks/bench_order.py`)\n", stamp() + "\n",
             f"Median over {args.rounds} interleaved rounds, µs per task; `base kernel` is `_kernels.py` at "
             f"`{args.base}` (before the order recording), compiled beside this tree's in one process. "
             f"1-minute load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end, on "
             f"{os.cpu_count()} cores: read the ratios, not the absolute times.\n",
             "| size | tasks | mean expansions | base kernel (batch) | this kernel (batch) | this / base | "
             "astar() | astar(record_order=True) | record / default |", "|" + "---|" * 9]
    for size, n, mean_exp, m in rows:
        lines.append(f"| {size}x{size} | {n} | {mean_exp:.0f} | {m['base kernel']:.1f} | {m['this kernel']:.1f} | "
                     f"{m['this kernel'] / m['base kernel']:.3f} | {m['astar()']:.1f} | "
                     f"{m['astar(record_order=True)']:.1f} | "
                     f"{m['astar(record_order=True)'] / m['astar()']:.3f} |")
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_section("order", text)


if __name__ == "__main__":
    main()
