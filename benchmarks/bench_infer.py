"""Inference (and CPU training) throughput of the cf network; writes the "infer" section of ``docs/benchmarks.md``.

Measures ``predict_cf`` milliseconds per sample on the bundled TransPath-size network (944,769 parameters; the
UPath net costs the same plus the skip additions) at batch 1, 8, 32, 128 on 64x64 maps and one 128x128 row, fp32
and bf16 (``fast=True``), with ``--threads`` torch threads (default 2). With ``--train-seconds S`` (> 0) it also
times training steps (batch 64, Adam, masked L2) for about S seconds per setting: fp32 vs bf16, channels_last vs
contiguous.

Usage::

    python benchmarks/bench_infer.py [--threads 2] [--train-seconds 30]

Numbers depend on what else runs on the machine: the load average is recorded next to each section.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import demote, write_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _load() -> str:
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return "?"


def _tasks(n: int, size: int, seed: int = 0):
    from upathfinder.dataset import LabelledDataset

    ds = LabelledDataset("beta-figures", size, n=n, seed=seed)
    _, _, _, grids, goals = ds.get_batch(range(n), with_tasks=True)
    return grids, goals


def time_predict(model, grids, goals, batch: int, fast: bool, min_s: float = 2.0, max_reps: int = 5) -> float:
    from upathfinder.nn.infer import predict_cf

    g, q = grids[:batch], goals[:batch]
    # Warm-up (allocator, oneDNN primitive cache); a single sample for slow settings keeps the run short.
    w = batch if min_s >= 2.0 else 1
    predict_cf(model, g[:w], q[:w], batch_size=w, fast=fast)
    ts = []
    t_end = time.perf_counter() + min_s
    while len(ts) < max_reps and (time.perf_counter() < t_end or not ts):
        t0 = time.perf_counter()
        predict_cf(model, g, q, batch_size=batch, fast=fast)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) / batch * 1e3


def time_train(seconds: float, bf16: bool, channels_last: bool, batch: int = 64) -> tuple[float, int]:
    from upathfinder.dataset import LabelledDataset
    from upathfinder.nn.model import ModelConfig, UPathNet
    from upathfinder.nn.train import masked_l2

    x, y, m = (torch.from_numpy(a) for a in LabelledDataset("beta-figures", 64, batch, 0).get_batch(range(batch)))
    net = UPathNet(ModelConfig(skips=True)).train()
    mf = torch.channels_last if channels_last else torch.contiguous_format
    net.to(memory_format=mf)
    x = x.contiguous(memory_format=mf)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    ts = []
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end or len(ts) < 2:
        t0 = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            p = net(x)[:, 0]
        loss = masked_l2(p, y, m)
        opt.zero_grad()
        loss.backward()
        opt.step()
        ts.append(time.perf_counter() - t0)
    # The first step builds oneDNN primitives: leave it out when there is more than one.
    return batch / statistics.median(ts[1:] if len(ts) > 1 else ts), len(ts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--train-seconds", type=float, default=0.0)
    ap.add_argument("--section", default="infer", help="section of docs/benchmarks.md to (re)write")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    from upathfinder.nn.infer import cpu_has_native_bf16
    from upathfinder.nn.weights import load_model

    model = load_model("transpath")
    native = bool(cpu_has_native_bf16())
    g64, q64 = _tasks(128, 64)
    g128, q128 = _tasks(32, 128)
    rows = []
    load0 = _load()
    for size, grids, goals, batches in ((64, g64, q64, (1, 8, 32, 128)), (128, g128, q128, (32,))):
        for b in batches:
            fp32 = time_predict(model, grids, goals, b, fast=False)
            bf16 = time_predict(model, grids, goals, b, fast=True, min_s=0.5, max_reps=2)
            rows.append((size, b, fp32, bf16))
            print(f"{size}x{size} batch {b:4d}: fp32 {fp32:8.2f} ms/sample   bf16 {bf16:8.2f} ms/sample", flush=True)
    load1 = _load()
    lines = [
        "## Inference: `predict_cf` (CPU)",
        "",
        f"- date: {dt.date.today().isoformat()}; machine: {_cpu_name()}, {os.cpu_count()} logical CPUs, "
        f"native bf16 = {cpu_has_native_bf16()}; torch {torch.__version__}, {a.threads} threads; "
        f"1-minute load average {load0} -> {load1} during the run",
        "- network: TransPath-size backbone (944,769 parameters), bundled `transpath` weights; channels_last, "
        "`torch.inference_mode`; median of repeated calls after one warm-up",
        "",
        "| map | batch | fp32 ms/sample | bf16 (`fast=True`) ms/sample |",
        "| --- | ---: | ---: | ---: |",
        *[f"| {s}x{s} | {b} | {f:.2f} | {h:.2f} |" for s, b, f, h in rows],
        "",
        "Targets: <= 15 ms fp32 and <= 8 ms bf16 per 64x64 sample at batch 32.",
    ]
    if a.train_seconds > 0:
        tr = []
        # bf16 without native support takes ~1.5 s per sample and step: time it at batch 16 to keep this short.
        for bf16, cl, b in ((False, False, 64), (False, True, 64), (True, True, 16 if not native else 64)):
            sps, n = time_train(a.train_seconds, bf16, cl, batch=b)
            tr.append((bf16, cl, b, sps, n, _load()))
            print(f"train batch {b} bf16={bf16} channels_last={cl}: {sps:.2f} samples/s ({n} steps)", flush=True)
        lines += [
            "",
            "## Training throughput (CPU, UPath net, Adam, masked L2)",
            "",
            f"- {a.threads} threads; about {a.train_seconds:.0f} s per setting; median step time "
            "(first step excluded)",
            "",
            "| precision | memory format | batch | samples/s | steps timed | load average |",
            "| --- | --- | ---: | ---: | ---: | ---: |",
            *[f"| {'bf16 autocast' if h else 'fp32'} | {'channels_last' if c else 'contiguous'} | {b} | {s:.2f} | "
              f"{n} | {ld} |" for h, c, b, s, n, ld in tr],
        ]
    write_section(a.section, demote("\n".join(lines)))
    print("wrote the infer section of docs/benchmarks.md")
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    raise SystemExit(main())
