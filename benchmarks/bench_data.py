"""Data pipeline speed: labelled 64x64 training samples/s per core, and the end-to-end UPF-64 build time.

Usage: .venv/bin/python benchmarks/bench_data.py [--samples 3000] [--workers 2] [--skip-build] [--no-write]

A labelled sample = one map from the generator + a uniform free goal + ``correction_factor`` (Dijkstra + cf),
timed in one process (one core). The target is >= 2,500 samples/s per core. The build times
``upathfinder suite build`` with the defaults (10 topologies x 2,000 tasks, seed 0) including the file write.
Results go to the "data" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import demote, machine, write_section  # noqa: E402

from upathfinder.core.dijkstra import correction_factor  # noqa: E402
from upathfinder.maps.registry import get_generator  # noqa: E402

GENERATORS = ("uniform", "beta", "figures", "beta-figures", "beta-figures-salt")


def labelled(name: str, n: int, seed: int = 0) -> tuple[float, float, float]:
    """(samples/s, generator us/sample, labelling us/sample) for ``n`` 64x64 samples in this process."""
    fn = get_generator(name)
    rng = np.random.default_rng(seed)
    for _ in range(20):  # warm-up: numba cache load, allocator
        g = fn(64, rng)
        correction_factor(g, tuple(np.argwhere(~g)[0]), "squeeze")
    t_gen = t_lab = 0.0
    t0 = time.perf_counter()
    for _ in range(n):
        a = time.perf_counter()
        grid = fn(64, rng)
        free = np.flatnonzero(~grid.ravel())
        if free.size == 0:
            continue
        k = int(free[rng.integers(free.size)])
        b = time.perf_counter()
        correction_factor(grid, (k // 64, k % 64), "squeeze")
        c = time.perf_counter()
        t_gen += b - a
        t_lab += c - b
    total = time.perf_counter() - t0
    return n / total, 1e6 * t_gen / n, 1e6 * t_lab / n


def build(workers: int) -> tuple[float, int, str]:
    from upathfinder.io.suite import save_suite
    from upathfinder.suites import build_suite

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        suite = build_suite("upf", 64, 2000, 0, "squeeze", workers=workers)
        path = save_suite(suite, Path(d) / "upf64.npz")
        dt = time.perf_counter() - t0
        data = path.read_bytes()
    return dt, len(data), hashlib.sha256(data).hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-build", action="store_true")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()

    load0 = os.getloadavg()[0]
    lines = ["# Data pipeline benchmarks", "",
             "Written by `benchmarks/bench_data.py`; rerun it to refresh.", "",
             f"Machine: {machine()}. Date: {datetime.date.today().isoformat()}.", "",
             "## Labelled 64x64 training samples per second, one core", "",
             "Sample = generator + uniform free goal + `correction_factor` (Dijkstra + cf), squeeze. "
             "Target: >= 2,500/s.", "",
             "| generator | samples/s | generator us | Dijkstra + cf us |", "| --- | ---: | ---: | ---: |"]
    for name in GENERATORS:
        rate, gen_us, lab_us = labelled(name, args.samples)
        row = f"| {name} | {rate:,.0f} | {gen_us:.1f} | {lab_us:.1f} |"
        print(row, flush=True)
        lines.append(row)
    if not args.skip_build:
        dt, size, digest = build(args.workers)
        lines += ["", "## UPF-64 build, end to end", "",
                  "`upathfinder suite build` defaults (10 topologies x 2,000 = 20,000 tasks, seed 0, squeeze) "
                  f"with `--workers {args.workers}`, including the file write: **{dt:.1f} s**; "
                  f"file {size / 1e6:.1f} MB, sha256 `{digest[:16]}...`."]
        print(lines[-1])
    lines += ["", f"1-minute load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end, on "
              f"{os.cpu_count()} cores: on a shared machine the per-core rates are lower bounds."]
    if not args.no_write:
        write_section("data", demote("\n".join(lines)))
        print("wrote the data section of docs/benchmarks.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
