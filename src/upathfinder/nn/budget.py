"""Size a OneCycle schedule to a wall-time budget from the measured step time."""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from upathfinder.nn.checkpoint import _rng_state, _set_rng_state
from upathfinder.nn.data import batch_loader
from upathfinder.nn.dist import log

__all__: list[str] = []


def fit_to_budget(cfg, dd, step_fn, ds, batches, workers, pin, validator, model, planned, t_start, device):
    """Time forward/backward passes (no update, RNG restored) and size total steps to the time budget."""
    rng = _rng_state(device)
    warm, timed = 2, []
    limit_s = min(60.0, 0.03 * cfg.time_budget_s)
    loader = batch_loader(ds, batches[: warm + 50], workers, pin)
    t_prev = time.perf_counter()
    for k, (x, y, m) in enumerate(loader):
        step_fn(x, y, m, update=False)
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        now = time.perf_counter()
        if k >= warm:
            timed.append(now - t_prev)
        t_prev = now
        if k >= warm and (sum(timed) >= limit_s or len(timed) >= 50):
            break
    del loader
    _set_rng_state(rng, device)
    # Median: robust to a stray slow step (worker start-up, another job on the machine).
    step_s = float(np.median(timed)) if timed else float("nan")
    val_s = 0.0
    if validator is not None and validator.batches:
        t0 = time.perf_counter()
        validator(model)
        val_s = time.perf_counter() - t0
    step_s = dd.max(step_s)
    val_s = dd.max(val_s)
    used = time.perf_counter() - t_start
    # 5% margin for checkpoints, logging and drift; validations are counted explicitly.
    avail = max(0.0, cfg.time_budget_s - used - 2 * val_s) * 0.95
    per_step = step_s * 1.03 + val_s / cfg.val_every_steps
    fit = max(1, int(avail / per_step)) if math.isfinite(per_step) and per_step > 0 else planned
    total = min(planned, fit)
    info = {"step_s": step_s, "val_s": val_s, "timed_steps": len(timed), "setup_s": used,
            "fit_steps": fit, "planned_steps": planned}
    if dd.main:
        log(f"measured {step_s:.3f} s/step (median of {len(timed)}), validation {val_s:.1f} s: "
             f"{fit} steps fit the {cfg.time_budget_s:.0f} s budget; schedule = {total} steps")
    return total, info
