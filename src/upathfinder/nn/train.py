"""Training loop for the cf network: masked L2, Adam + OneCycle, resumable, device-agnostic, DDP.

Recipe (paper defaults in :class:`TrainConfig`): beta-figures 64x64 maps labelled on the fly, 512,000 samples,
50 epochs, batch 512, Adam with OneCycleLR (max lr 8e-3), grad clip 1.0, loss = masked L2 over free non-goal
cells. When no ``lr`` is given the max lr is scaled with the global batch, ``8e-3 * min(1, batch / 512)``:
measured on this network, 8e-3 at batch 64 collapses to a constant cf = 1, 2e-3 drifts, 1e-3 with clip 1.0
trains stably.

Schedule and time budget (``budget_mode``):

* ``"fit"`` (default when ``time_budget_s`` is set): before the first update, a few forward/backward passes
  on real batches (no optimizer step; the RNG is restored afterwards, so they leave no trace) measure the step
  time, and the OneCycle schedule is sized to the number of steps that fit the budget (never more than
  ``epochs`` x ``samples / batch``). The chosen ``total_steps`` is stored in the checkpoint, so a resumed run
  keeps it (a larger budget on resume does not lengthen the schedule).
* ``"stop"``: ``samples`` x ``epochs`` (or ``max_steps``) define the schedule; the budget only stops the run
  early.

Either way the budget is a cap on the run's wall time (set-up and timing passes included, summed over resumes):
no step or validation starts once it is spent, so the run ends at most one step plus one (final) validation
after it, and keeps the best validation checkpoint. Without a budget, a run whose estimated time left exceeds an
hour says so after its first steps, and how to bound it (:func:`upathfinder.nn.budget.eta_warning`).

Determinism and resume: item ``i`` is a pure function of ``(data, size, seed, i)`` (:mod:`upathfinder.dataset`), the
item order of an epoch is a pure function of ``(seed, epoch)`` (:func:`upathfinder.nn.data.epoch_order`) and the
data position is the global step. ``OUT/checkpoint.pt`` (model, optimizer, scheduler, per-rank torch RNG
states, step, best validation loss, samples seen, elapsed time, config as JSON) is written atomically every
``checkpoint_every_s`` seconds and at the end; ``resume=True`` continues from it and reaches the same state as
an uninterrupted run (bit for bit on CPU with the same thread count). It is loaded with ``weights_only=True``.

Distributed: under ``torchrun`` (``WORLD_SIZE > 1``) each rank trains on its slice of every global batch
(``batch_size`` is global and must divide by the world size), gradients are averaged by DDP (each rank's loss
is its own masked mean), rank 0 validates and writes files. Backend: NCCL on CUDA, gloo on CPU.

Outputs in ``out``: ``config.json`` (the full run config), ``metrics.jsonl`` (one JSON object per log /
validation event), ``checkpoint.pt``, ``best.safetensors`` + ``best.json`` and ``last.safetensors`` +
``last.json`` (:func:`upathfinder.nn.weights.save_model` format).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import sys
import time
from dataclasses import fields, replace
from pathlib import Path

import torch

from upathfinder.dataset import LabelledDataset
from upathfinder.errors import InputError
from upathfinder.nn.budget import eta_warning, fit_to_budget, over_budget
from upathfinder.nn.checkpoint import (
    CHECKPOINT,
    Ema,
    _atomic_torch_save,
    _rng_state,
    _set_rng_state,
    _truncate_metrics,
    load_checkpoint,
)
from upathfinder.nn.data import BatchDataset, rank_batches
from upathfinder.nn.dist import _Dist, _GracefulStop
from upathfinder.nn.infer import autocast_context, cpu_has_native_bf16
from upathfinder.nn.model import UPathNet, count_parameters, from_transpath
from upathfinder.nn.probe import make_probe, run_probe
from upathfinder.nn.train_config import PRECISION_FIELDS, RUN_CONTROL_FIELDS, TrainConfig, default_lr
from upathfinder.nn.validate import _Validator, cf_loss, masked_l2
from upathfinder.nn.weights import load_model, save_model

__all__ = ["TrainConfig", "train", "masked_l2", "default_lr", "weights_digest", "RUN_CONTROL_FIELDS",
           "CHECKPOINT"]



def _log(msg: str, bar=None) -> None:
    if bar is not None and not getattr(bar, "disable", True):
        bar.write(f"[train] {msg}", file=sys.stderr)
    else:
        print(f"[train] {msg}", file=sys.stderr, flush=True)


def _loader(ds: BatchDataset, batches: list[list[int]], workers: int, pin: bool):
    # Own generator: creating a loader iterator draws a base seed, which must not come from the global RNG
    # (that stream drives dropout, and a resumed run creates its loader at a different step).
    return torch.utils.data.DataLoader(ds, batch_size=None, sampler=batches, num_workers=workers,
                                       pin_memory=pin, persistent_workers=False,
                                       prefetch_factor=4 if workers > 0 else None,
                                       generator=torch.Generator().manual_seed(0))


def _build_model(cfg: TrainConfig) -> UPathNet:
    model = UPathNet(cfg.model_config())
    if cfg.warm_start:
        src = load_model(cfg.warm_start)
        try:
            from_transpath(model, src.state_dict())
        except Exception as e:  # noqa: BLE001 - re-raised with the run's context
            raise InputError(f"warm start {cfg.warm_start!r} does not fit the run's architecture: "
                             f"{str(e)[:300]}") from None
    return model



def _warn_long_eta(cfg: TrainConfig, dd: _Dist, steps_done: int, remaining: int, t_prev: float | None,
                   last_val: dict, bar) -> float | None:
    """After this invocation's 2nd step, time that step and warn (once) when the run would take over an hour.

    Returns the clock to pass back on the next call (None once the check is done)."""
    if steps_done == 1:
        return time.perf_counter()  # the 1st step includes the loader's start: time the 2nd
    if steps_done == 2 and t_prev is not None and dd.main:
        val_s = float(last_val.get("val_time_s", 0.0)) + float(last_val.get("plan", {}).get("time_s", 0.0))
        msg = eta_warning(cfg, remaining, time.perf_counter() - t_prev, val_s)
        if msg:
            _log(msg, bar)
    return None


# ------------------------------------------------------------------------------------------------------ the
# loop

def train(cfg: TrainConfig) -> dict:
    """Run (or resume) training; returns a summary dict (also the last line of ``metrics.jsonl``).

    Example:
        >>> import tempfile
        >>> s = train(TrainConfig(out=tempfile.mkdtemp(), size=16, samples=8, epochs=1, batch_size=4,
        ...                       hidden=32, stages=1, attn_blocks=1, val_samples=4, eval_tasks=0,
        ...                       device="cpu", progress=False))
        >>> s["step"]
        2
    """
    t_start = time.perf_counter()
    out = Path(cfg.out)
    ckpt_path = out / CHECKPOINT
    dd = _Dist(cfg.device)
    device = dd.device
    if cfg.bf16 is None:  # auto: record what was used, so the config and the checkpoint say it
        cfg = replace(cfg, bf16=cfg.resolved_bf16(device))
    stopper = _GracefulStop().__enter__()
    created = False  # set once this run made OUT: a failure before its first checkpoint removes it again
    try:
        if cfg.batch_size % dd.world:
            raise InputError(f"batch_size={cfg.batch_size} is not divisible by the world size {dd.world}")
        local_bs = cfg.batch_size // dd.world
        ckpt = None
        if cfg.resume and ckpt_path.exists():
            ckpt = load_checkpoint(ckpt_path)
            old = TrainConfig.from_dict(json.loads(ckpt["config_json"]))
            diff = [f.name for f in fields(TrainConfig) if f.name not in RUN_CONTROL_FIELDS | PRECISION_FIELDS
                    and getattr(old, f.name) != getattr(cfg, f.name)]
            precision_change = [f"{k}: {getattr(old, k)!r} -> {getattr(cfg, k)!r}" for k in sorted(PRECISION_FIELDS)
                                if getattr(old, k) != getattr(cfg, k)]
            if diff:
                raise InputError(f"{ckpt_path}: --resume with a different recipe: "
                                 + ", ".join(f"{k}={getattr(cfg, k)!r} (checkpoint {getattr(old, k)!r})"
                                             for k in diff))
            if ckpt["world"] != dd.world:
                raise InputError(f"{ckpt_path}: saved with world size {ckpt['world']}, resuming with "
                                 f"{dd.world}")
            if precision_change and dd.main:
                _log(f"resuming with changed precision ({'; '.join(precision_change)}): valid, but no longer "
                     f"bit-exact with an uninterrupted run from step {ckpt['step']}")
        elif cfg.resume and dd.main:
            _log(f"no checkpoint at {ckpt_path}; starting fresh")
        if cfg.threads is not None:
            torch.set_num_threads(int(cfg.threads))
        if dd.main:
            created = not out.exists()
            out.mkdir(parents=True, exist_ok=True)
        dd.barrier()

        torch.manual_seed(cfg.seed)
        model = _build_model(cfg)
        # Dropout masks differ per rank (independent noise); weights are identical (DDP broadcasts rank 0's).
        torch.manual_seed(cfg.seed * 1_000_003 + 1 + dd.rank)
        if device.type == "cuda":
            torch.backends.cudnn.benchmark = True  # fixed input shapes: autotuned conv kernels pay off
            torch.backends.cuda.matmul.allow_tf32 = True
        use_cl = cfg.resolved_channels_last(device)
        mf = torch.channels_last if use_cl else torch.contiguous_format
        model.to(device, memory_format=mf)
        lr = cfg.resolved_lr()
        opt_cls = torch.optim.AdamW if cfg.optimizer == "adamw" else torch.optim.Adam
        opt = opt_cls(model.parameters(), lr=lr, weight_decay=cfg.weight_decay)
        bare = torch.compile(model) if cfg.compile else model  # same parameters; compiled on first call
        net = bare
        if dd.enabled:
            net = torch.nn.parallel.DistributedDataParallel(
                model, device_ids=[device.index] if device.type == "cuda" else None)
            if cfg.compile:
                net = torch.compile(net)

        train_ds = BatchDataset(LabelledDataset(cfg.data, cfg.size, cfg.samples, cfg.seed))
        spe = cfg.samples // cfg.batch_size  # steps per epoch
        planned = cfg.epochs * spe
        if cfg.max_steps is not None:
            planned = min(planned, cfg.max_steps)
        workers = cfg.num_workers
        if workers < 0:
            workers = max(1, (os.cpu_count() or 2) // max(1, dd.world) - 1) if device.type == "cuda" else 0
        pin = device.type == "cuda"

        def batches_from(step: int) -> list[list[int]]:
            ep, b = divmod(step, spe)
            return rank_batches(cfg.samples, cfg.seed, ep, local_bs, dd.rank, dd.world)[b:]

        def step_fn(x, y, m, update: bool):
            # Timing passes (update=False) use the bare module: no DDP collectives, so ranks may stop at
            # different counts without deadlocking.
            mod = net if update else bare
            x = x.to(device, non_blocking=True)
            y = y.to(device, non_blocking=True)
            m = m.to(device, non_blocking=True)
            if use_cl:
                x = x.contiguous(memory_format=torch.channels_last)
            with autocast_context(device, cfg.bf16):
                pred = mod(x)[:, 0]
            loss = cf_loss(pred, y, m, cfg.loss, cfg.no_mask, cfg.asym_weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if not update:
                opt.zero_grad(set_to_none=True)
                return loss.detach(), 0.0
            gn = 0.0
            if cfg.grad_clip > 0:
                gn = torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            opt.step()
            sched.step()
            if ema is not None:
                ema.update(model)
            return loss.detach(), gn

        validator = _Validator(cfg, device) if dd.main else None
        ema = Ema(model, cfg.ema_decay) if cfg.ema_decay > 0 else None
        probe = make_probe(cfg) if dd.main else None

        def eval_model() -> UPathNet:
            return ema.model if ema is not None else model
        info = {"rank0_device": str(device), "world": dd.world, "local_batch": local_bs, "lr": lr,
                "lr_source": "given" if cfg.lr is not None else "8e-3 * min(1, batch/512)",
                "parameters": count_parameters(model), "model": model.config.to_dict(), "workers": workers,
                "torch": torch.__version__, "threads": torch.get_num_threads()}

        if ckpt is not None:
            total_steps = int(ckpt["total_steps"])
            step = int(ckpt["step"])
            elapsed_prev = float(ckpt["elapsed_s"])
            best = float(ckpt["best_val"])
            samples_seen = int(ckpt["samples_seen"])
            model.load_state_dict(ckpt["model"], strict=True)
            if ema is not None:
                if "ema" not in ckpt:
                    raise InputError(f"{ckpt_path}: the run averages weights (ema_decay={cfg.ema_decay}) but the "
                                     f"checkpoint has no average")
                ema.load(ckpt["ema"])
            best_plan = float(ckpt.get("best_plan", -math.inf))
            # Scheduler first: its constructor resets the optimizer's lr/momentum, which the optimizer state
            # (saved mid-schedule) then overwrites.
            sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=total_steps,
                                                        pct_start=cfg.pct_start)
            opt.load_state_dict(ckpt["optimizer"])
            sched.load_state_dict(ckpt["scheduler"])
            _set_rng_state(ckpt["rng"][dd.rank], device)
            fit_info = json.loads(ckpt.get("fit_json", "{}"))
            if dd.main:
                _truncate_metrics(out / "metrics.jsonl", step)
                _log(f"resumed {ckpt_path} at step {step}/{total_steps} (best val {best:.6g})")
        else:
            step, elapsed_prev, best, samples_seen = 0, 0.0, math.inf, 0
            best_plan = -math.inf
            total_steps, fit_info, fit_val = planned, {}, None
            if cfg.time_budget_s is not None and cfg.budget_mode == "fit":
                total_steps, fit_info, fit_val = fit_to_budget(cfg, dd, step_fn, train_ds, batches_from(0), workers,
                                                       pin, validator, model, planned, t_start, device)
            sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=total_steps,
                                                        pct_start=cfg.pct_start)
        info.update(total_steps=total_steps, planned_steps=planned, steps_per_epoch=spe, fit=fit_info)
        if dd.main and total_steps <= cfg.val_every_steps:
            _log(f"note: {total_steps} steps <= val_every_steps={cfg.val_every_steps}: validation (and the best "
                 f"checkpoint) only at the start and the end; pass a smaller --val-every for more")
        if dd.main and cfg.bf16 and device.type == "cpu" and cpu_has_native_bf16() is False:
            _log("WARNING: --bf16 on a CPU without AVX512-BF16/AMX: bf16 is emulated and much slower than "
                 "fp32 (measured ~12x on an AVX2 machine for this network); drop --bf16 on this machine")
        if dd.main:
            conf = json.dumps({"train": cfg.to_dict(), "run": info}, indent=2)
            (out / "config.json").write_text(conf + "\n")
            _log(f"{count_parameters(model):,} parameters, device {device} x{dd.world}, global batch "
                 f"{cfg.batch_size}, max lr {lr:g} ({info['lr_source']}), {total_steps} steps "
                 f"({total_steps * cfg.batch_size:,} samples), bf16={cfg.bf16}, "
                 f"channels_last={use_cl}, workers={workers}, threads={torch.get_num_threads()}")

        metrics = open(out / "metrics.jsonl", "a") if dd.main else None  # noqa: SIM115 - closed in finally
        run_t0 = time.perf_counter()
        last_ckpt_t = run_t0

        def elapsed() -> float:  # what the budget caps: this invocation from its start, set-up included
            return elapsed_prev + (time.perf_counter() - t_start)

        def write(rec: dict) -> None:
            if metrics is not None:
                metrics.write(json.dumps(rec) + "\n")
                metrics.flush()

        def save_ckpt() -> None:
            rngs = dd.gather(_rng_state(device))
            if dd.main:
                _atomic_torch_save({
                    "model": model.state_dict(), "optimizer": opt.state_dict(),
                    "scheduler": sched.state_dict(),
                    "rng": rngs, "step": step, "total_steps": total_steps, "best_val": best,
                    "samples_seen": samples_seen, "elapsed_s": elapsed(), "world": dd.world,
                    "config_json": json.dumps(cfg.to_dict()), "fit_json": json.dumps(fit_info),
                    "best_plan": best_plan, **({"ema": ema.state()} if ema is not None else {}),
                }, ckpt_path)

        def weights_meta(val: dict) -> dict:
            recipe = {k: v for k, v in cfg.to_dict().items() if k not in RUN_CONTROL_FIELDS}
            return {"training": {"recipe": recipe,
                                 "lr": lr, "total_steps": total_steps, "world": dd.world},
                    "samples_seen": samples_seen, "step": step, "val_loss": val.get("val_loss"),
                    "val": val, "wall_time_s": elapsed(), "warm_start": cfg.warm_start,
                    "ema_decay": cfg.ema_decay, "ema_updates": ema.updates if ema is not None else None,
                    "license": "MIT" + (" (warm start: TransPath weights, MIT, see LICENSE-transpath)"
                                        if cfg.warm_start else ""),
                    "attribution": "upathfinder" + ("; initial weights TransPath (Kirilenko et al., AAAI 2023)"
                                              if cfg.warm_start else "")}

        def validate(done: dict | None = None) -> dict:
            """Validate (``done``: this state's validation, already computed and timed), record, keep the best."""
            nonlocal best, best_plan
            val = {}
            if dd.main and validator is not None:
                t0 = time.perf_counter()
                em = eval_model()
                val = dict(done) if done is not None else validator(em)
                val["val_time_s"] = val["val_time_s"] if done is not None else time.perf_counter() - t0
                if val.get("val_loss") is not None and val["val_loss"] < best:
                    best = val["val_loss"]
                    save_model(em, out / "best", weights_meta(val))
                if probe is not None:
                    t1 = time.perf_counter()
                    val["plan"] = run_probe(probe, em, cfg, device)
                    val["plan"]["time_s"] = time.perf_counter() - t1
                    score = val["plan"]["score"]
                    if score > best_plan:
                        best_plan = score
                        save_model(em, out / "best-plan", weights_meta(val))
                    val["best_plan"] = best_plan
                write({"event": "val", "step": step, "samples": samples_seen, "elapsed_s": elapsed(), **val,
                       "best_val": best})
            dd.barrier()
            return val

        from upathfinder.progress import progress

        bar = progress(total=total_steps, desc="train", unit="step",
                       disable=None if (cfg.progress and dd.main) else True)
        bar.update(step)
        net.train()
        stop_reason = "done"
        loss_acc, loss_n, t_log, s_log = torch.zeros((), device=device), 0, time.perf_counter(), samples_seen
        last_val: dict = {}
        first_step, eta_t, validated_at = step, None, None
        if step == 0 and ckpt is None and not dd.broadcast_flags([float(over_budget(cfg, elapsed()))])[0]:
            last_val, validated_at = validate(fit_val), 0
        while step < total_steps:
            if dd.broadcast_flags([float(over_budget(cfg, elapsed()))])[0]:
                stop_reason = "time_budget"  # spent before the first step of this invocation
                break
            loader = _loader(train_ds, batches_from(step), workers, pin)
            for x, y, m in loader:
                loss, _ = step_fn(x, y, m, update=True)
                step += 1
                eta_t = _warn_long_eta(cfg, dd, step - first_step, total_steps - step, eta_t, last_val, bar)
                samples_seen += cfg.batch_size
                loss_acc += loss  # stays on the device: no sync per step
                loss_n += 1
                bar.update(1)
                if step % cfg.log_every_steps == 0 or step == total_steps:
                    now = time.perf_counter()
                    sps = (samples_seen - s_log) / max(now - t_log, 1e-9)
                    rec = {"event": "train", "step": step, "epoch": (step - 1) // spe,
                           "samples": samples_seen, "loss": float(loss_acc) / loss_n,
                           "lr": sched.get_last_lr()[0], "samples_per_s": sps, "elapsed_s": elapsed()}
                    write(rec)
                    bar.set_postfix(loss=f"{rec['loss']:.4g}", sps=f"{sps:.0f}", refresh=False)
                    loss_acc, loss_n, t_log, s_log = torch.zeros((), device=device), 0, now, samples_seen
                now = time.perf_counter()
                flags = [float(now - last_ckpt_t >= cfg.checkpoint_every_s), float(over_budget(cfg, elapsed())),
                         float(stopper.hit)]
                flags = dd.broadcast_flags(flags)
                # a spent budget skips this validation: the final one follows at once
                if step % cfg.val_every_steps == 0 and step < total_steps and not (flags[1] or flags[2]):
                    last_val = validate()
                    if last_val.get("val_loss") is not None:
                        bar.set_postfix(loss=f"{float(loss):.4g}", val=f"{last_val['val_loss']:.4g}",
                                        refresh=False)
                if flags[0] or flags[1] or flags[2]:
                    save_ckpt()
                    last_ckpt_t = time.perf_counter()
                if (flags[1] or flags[2]) and step < total_steps:
                    stop_reason = "signal" if flags[2] else "time_budget"
                    break
                if step >= total_steps:
                    break
            del loader
            if stop_reason != "done":
                break
        bar.close()
        # a final validation, unless this invocation trained nothing and already validated this state
        final = step == total_steps or stop_reason != "done"
        last_val = validate() if final and validated_at != step else last_val
        save_ckpt()
        if dd.main:
            save_model(eval_model(), out / "last", weights_meta(last_val))
            if not (out / "best.safetensors").exists():
                save_model(eval_model(), out / "best", weights_meta(last_val))
        summary = {"event": "end", "step": step, "total_steps": total_steps, "samples": samples_seen,
                   "best_val": best, "stop": stop_reason, "elapsed_s": elapsed(),
                   "weights_sha256": weights_digest(model), **last_val}
        write(summary)
        if metrics is not None:
            metrics.close()
            _log(f"{stop_reason} at step {step}/{total_steps}, best val {best:.6g}, {elapsed():.0f} s; "
                 f"weights in {out}")
        dd.barrier()
        return summary
    except BaseException:
        if created and not (out / CHECKPOINT).exists():
            shutil.rmtree(out, ignore_errors=True)  # no half-filled folder from a run that never checkpointed
        raise
    finally:
        stopper.__exit__(None, None, None)
        dd.close()


def weights_digest(model: torch.nn.Module) -> str:
    """sha256 over the state dict (sorted keys, CPU bytes): equal digests = bit-identical weights.

    Example:
        >>> m = torch.nn.Linear(2, 2)
        >>> weights_digest(m) == weights_digest(m)
        True
    """
    h = hashlib.sha256()
    for k, v in sorted(model.state_dict().items()):
        h.update(k.encode())
        h.update(v.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()
