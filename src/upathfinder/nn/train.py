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

Either way the run stops cleanly at the budget (cumulative training wall time over resumes) and keeps the best
validation checkpoint.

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
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist

from upathfinder.dataset import LabelledDataset, val_seed
from upathfinder.errors import InputError
from upathfinder.io.atomic import atomic_open
from upathfinder.nn.data import BatchDataset, rank_batches
from upathfinder.nn.infer import autocast_context, cpu_has_native_bf16, resolve_device
from upathfinder.nn.model import ModelConfig, UPathNet, count_parameters, from_transpath
from upathfinder.nn.weights import load_model, save_model

__all__ = ["TrainConfig", "train", "masked_l2", "default_lr", "weights_digest", "RUN_CONTROL_FIELDS",
           "CHECKPOINT"]

CHECKPOINT = "checkpoint.pt"
#: Fields that may differ between a run and its resumption (they do not change what is computed).
RUN_CONTROL_FIELDS = frozenset({"out", "resume", "device", "num_workers", "checkpoint_every_s", "progress",
                                "channels_last",
                                "time_budget_s", "budget_mode", "log_every_steps"})


def _h(text: str, default=None, **kw):
    return field(default=default, metadata={"help": text}, **kw)


@dataclass
class TrainConfig:
    """Every setting of a training run (saved as ``OUT/config.json``).

    Example:
        >>> TrainConfig(out="/tmp/x").resolved_lr()
        0.008
        >>> TrainConfig(out="/tmp/x", batch_size=64).resolved_lr()
        0.001
    """

    out: str = _h("output directory (config.json, metrics.jsonl, checkpoint.pt, best/last weights)",
                  "runs/upath")
    data: str = _h("map generator of the training and validation data (upathfinder.maps.registry)", "beta-figures")
    size: int = _h("map side in cells", 64)
    samples: int = _h("distinct training items (one epoch)", 512_000)
    val_samples: int = _h("validation items (disjoint seed: seed + 1_000_003)", 1024)
    epochs: int = _h("epochs over the training items", 50)
    batch_size: int = _h("global batch size (split over DDP ranks)", 512)
    lr: float | None = _h("OneCycle max lr; None = 8e-3 * min(1, batch_size / 512)", None)
    optimizer: str = _h("adam | adamw", "adam")
    weight_decay: float = _h("weight decay (adamw: decoupled)", 0.0)
    pct_start: float = _h("OneCycle warm-up fraction", 0.3)
    grad_clip: float = _h("max gradient norm (0 = off)", 1.0)
    max_steps: int | None = _h("cap on the total optimizer steps (the schedule is sized to it)", None)
    hidden: int = _h("network width", 64)
    stages: int | None = _h("down/up stages; None = log2(size / 8) (8x8 bottleneck)", None)
    attn_blocks: int = _h("transformer blocks", 4)
    heads: int = _h("attention heads", 4)
    dropout: float = _h("dropout", 0.15)
    skips: bool = _h("UPath skip connections (False = TransPath)", True)
    skip_gate: bool = _h("zero-initialised learnable scalar per skip", False)
    no_mask: bool = _h("ablation: plain MSE over all cells instead of the masked L2", False)
    warm_start: str | None = _h("None | 'transpath' | a weights path: initial weights (skip gates at 0)",
                                None)
    bf16: bool = _h("bf16 autocast (CUDA AMP / CPU autocast)", False)
    channels_last: bool | None = _h("channels_last memory format; None = auto (CUDA: on; CPU: off, measured "
                                    "slower for training on AVX2 CPUs)", None)
    device: str = _h("cpu | cuda | cuda:N | auto", "auto")
    num_workers: int = _h("DataLoader workers building batches; -1 = auto (cuda: all cores but one, cpu: 0)",
                          -1)
    seed: int = _h("seed of data, order, init and dropout", 0)
    checkpoint_every_s: float = _h("seconds between checkpoints", 120.0)
    val_every_steps: int = _h("steps between validations (also at the end)", 500)
    log_every_steps: int = _h("steps between metrics.jsonl training records", 10)
    eval_tasks: int = _h("validation tasks for the planning metric (A* expansions ratio); 0 = off", 32)
    time_budget_s: float | None = _h("stop cleanly after this much training wall time (summed over resumes)",
                                     None)
    budget_mode: str = _h("'fit': size the schedule to the budget from measured step time; 'stop': only stop",
                          "fit")
    resume: bool = _h("continue from OUT/checkpoint.pt", False)
    progress: bool = _h("show a progress bar", True)

    def __post_init__(self) -> None:
        pos = {"size": self.size, "samples": self.samples, "epochs": self.epochs,
               "batch_size": self.batch_size, "val_every_steps": self.val_every_steps,
               "log_every_steps": self.log_every_steps}
        for k, v in pos.items():
            if int(v) < 1:
                raise InputError(f"TrainConfig: {k}={v} must be >= 1")
        if self.samples < self.batch_size:
            raise InputError(f"TrainConfig: samples={self.samples} < batch_size={self.batch_size}")
        if self.val_samples < 0 or self.eval_tasks < 0:
            raise InputError("TrainConfig: val_samples and eval_tasks must be >= 0")
        if self.optimizer not in ("adam", "adamw"):
            raise InputError(f"TrainConfig: optimizer={self.optimizer!r} (use adam or adamw)")
        if self.budget_mode not in ("fit", "stop"):
            raise InputError(f"TrainConfig: budget_mode={self.budget_mode!r} (use fit or stop)")
        if self.lr is not None and not self.lr > 0:
            raise InputError(f"TrainConfig: lr={self.lr} must be > 0")
        if self.max_steps is not None and self.max_steps < 1:
            raise InputError(f"TrainConfig: max_steps={self.max_steps} must be >= 1")
        if self.time_budget_s is not None and not self.time_budget_s > 0:
            raise InputError(f"TrainConfig: time_budget_s={self.time_budget_s} must be > 0")
        self.model_config()  # fail early on a bad architecture

    def resolved_lr(self) -> float:
        """The OneCycle max lr actually used."""
        if self.lr is not None:
            return float(self.lr)
        return 8e-3 * min(1.0, self.batch_size / 512)

    def resolved_channels_last(self, device: torch.device) -> bool:
        """channels_last unless set: on for CUDA, off for CPU (fp32 training measured ~10-25% slower with it)."""
        if self.channels_last is not None:
            return bool(self.channels_last)
        return device.type == "cuda"

    def resolved_stages(self) -> int:
        if self.stages is not None:
            return int(self.stages)
        s = self.size // 8
        if self.size % 8 or s & (s - 1):
            raise InputError(f"TrainConfig: size={self.size} is not 8 * 2**k; give stages explicitly")
        return int(math.log2(s))

    def model_config(self) -> ModelConfig:
        return ModelConfig(hidden=self.hidden, stages=self.resolved_stages(), attn_blocks=self.attn_blocks,
                           heads=self.heads, dropout=self.dropout, skips=self.skips, skip_gate=self.skip_gate,
                           norm_groups=min(32, self.hidden))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise InputError(f"TrainConfig: unknown key(s) {unknown}")
        return cls(**d)


def default_lr(batch_size: int) -> float:
    """``8e-3 * min(1, batch_size / 512)``.

    Example:
        >>> default_lr(128)
        0.002
    """
    return 8e-3 * min(1.0, batch_size / 512)


def masked_l2(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor,
              no_mask: bool = False) -> torch.Tensor:
    """``sum(mask * (pred - target)**2) / sum(mask)`` over the batch (plain MSE with ``no_mask``).

    Obstacle and goal cells (mask 0) contribute nothing, so their predictions never change the loss.

    Example:
        >>> p = torch.tensor([[0.5, 0.0]]); t = torch.tensor([[1.0, 1.0]]); m = torch.tensor([[1.0, 0.0]])
        >>> float(masked_l2(p, t, m))
        0.25
    """
    d2 = (pred.float() - target.float()) ** 2
    if no_mask:
        return d2.mean()
    m = mask.float()
    return (d2 * m).sum() / m.sum().clamp_min(1.0)


# -----------------------------------------------------------------------------------------------------------
# utils

class _Dist:
    def __init__(self, device_arg: str):
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        self.enabled = self.world > 1
        dev = resolve_device(device_arg)
        if dev.type == "cuda" and self.enabled:
            dev = torch.device("cuda", self.local_rank)
            torch.cuda.set_device(dev)
        self.device = dev
        self.owns_group = False
        if self.enabled and not dist.is_initialized():
            dist.init_process_group("nccl" if dev.type == "cuda" else "gloo")
            self.owns_group = True

    @property
    def _comm_device(self) -> torch.device:
        # NCCL only moves CUDA tensors; gloo wants CPU ones.
        return self.device if self.device.type == "cuda" else torch.device("cpu")

    @property
    def main(self) -> bool:
        return self.rank == 0

    def broadcast_flags(self, flags: list[float]) -> list[float]:
        if not self.enabled:
            return flags
        t = torch.tensor(flags, dtype=torch.float64, device=self._comm_device)
        dist.broadcast(t, 0)
        return t.tolist()

    def max(self, v: float) -> float:
        if not self.enabled:
            return v
        t = torch.tensor([v], dtype=torch.float64, device=self._comm_device)
        dist.all_reduce(t, op=dist.ReduceOp.MAX)
        return float(t.item())

    def gather(self, obj):
        if not self.enabled:
            return [obj]
        out = [None] * self.world
        dist.all_gather_object(out, obj)
        return out

    def barrier(self) -> None:
        if self.enabled:
            dist.barrier()

    def close(self) -> None:
        if self.owns_group and dist.is_initialized():
            dist.destroy_process_group()


def _atomic_torch_save(obj, path: Path) -> None:
    with atomic_open(path, "wb") as fh:
        torch.save(obj, fh)


def _rng_state(device: torch.device) -> dict:
    st = {"cpu": torch.get_rng_state()}
    if device.type == "cuda":
        st["cuda"] = torch.cuda.get_rng_state(device)
    return st


def _set_rng_state(st: dict, device: torch.device) -> None:
    torch.set_rng_state(st["cpu"])
    if device.type == "cuda" and "cuda" in st:
        torch.cuda.set_rng_state(st["cuda"], device)


class _GracefulStop:
    """SIGTERM (``kill PID``, torchrun shutdown) asks the loop to stop after the current step, checkpoint and
    write weights; a second SIGTERM aborts at once. SIGINT keeps its default (it also reaches DataLoader workers)."""

    def __init__(self):
        self.hit = False
        self._old = None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGTERM, self._handler)
        return self

    def _handler(self, signum, frame):
        if self.hit:
            raise KeyboardInterrupt("second SIGTERM")
        self.hit = True
        print("[train] SIGTERM: stopping after this step (checkpoint + weights); send again to abort",
              file=sys.stderr, flush=True)

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
        return False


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


class _Validator:
    """Fixed validation set (built once, kept in memory) + planning metric on its first ``eval_tasks``
    tasks."""

    def __init__(self, cfg: TrainConfig, device: torch.device):
        self.cfg = cfg
        self.device = device
        self.channels_last = cfg.resolved_channels_last(device)
        self.n = cfg.val_samples
        self.batches = []
        if self.n == 0:
            return
        ds = LabelledDataset(cfg.data, cfg.size, cfg.val_samples, val_seed(cfg.seed))
        bs = max(1, min(cfg.batch_size, 256))
        for s in range(0, self.n, bs):
            x, y, m, g, q = ds.get_batch(range(s, min(self.n, s + bs)), with_tasks=True)
            self.batches.append((torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(m), g, q))
        self.tasks = None
        k = min(cfg.eval_tasks, self.n)
        if k:
            try:
                self.tasks = self._make_tasks(k)
            except ImportError:  # planner not available in this build: skip the metric
                self.tasks = None

    def _make_tasks(self, k: int):
        from upathfinder.core.astar import astar_batch
        from upathfinder.core.dijkstra import dijkstra_batch

        grids = np.concatenate([b[3] for b in self.batches])[:k]
        goals = np.concatenate([b[4] for b in self.batches])[:k]
        hstar = dijkstra_batch(grids, goals, diagonal="squeeze")
        starts = np.empty((k, 2), dtype=np.int64)
        for j in range(k):
            h = hstar[j]
            ok = np.isfinite(h) & ~grids[j] & (h > 0)
            vals = h[ok]
            far = ok & (h >= np.quantile(vals, 0.7))
            cells = np.argwhere(far)
            rng = np.random.default_rng(np.random.SeedSequence([val_seed(self.cfg.seed), j, 1]))
            starts[j] = cells[rng.integers(len(cells))]
        base = astar_batch(grids, starts, goals, diagonal="squeeze")
        return {"grids": grids, "goals": goals, "starts": starts, "base": base, "astar_batch": astar_batch}

    @torch.no_grad()
    def __call__(self, model: UPathNet) -> dict:
        if not self.batches:
            return {}
        was = model.training
        model.eval()
        tot, cnt, mae, preds = 0.0, 0.0, 0.0, []
        for x, y, m, _, _ in self.batches:
            xb = x.to(self.device)
            if self.channels_last:
                xb = xb.contiguous(memory_format=torch.channels_last)
            with autocast_context(self.device, self.cfg.bf16):
                p = model(xb)[:, 0].float().cpu()
            d = (p - y)
            if self.cfg.no_mask:
                mm = torch.ones_like(m)
            else:
                mm = m
            tot += float((d * d * mm).sum())
            mae += float((d.abs() * m).sum())
            cnt_b = float(mm.sum())
            cnt += cnt_b
            if self.tasks is not None and sum(len(q) for q in preds) < len(self.tasks["goals"]):
                preds.append(p.numpy())
        n_mask = float(sum(b[2].sum() for b in self.batches))
        out = {"val_loss": tot / max(cnt, 1.0), "val_mae": mae / max(n_mask, 1.0)}
        if self.tasks is not None:
            out.update(self._planning(np.concatenate(preds)[: len(self.tasks["goals"])]))
        model.train(was)
        return out

    def _planning(self, cf: np.ndarray) -> dict:
        from upathfinder.core.grid import octile

        t = self.tasks
        h = np.stack([octile(cf.shape[1:], t["goals"][j]) / np.maximum(cf[j].astype(np.float64), 1e-9)
                      for j in range(len(cf))])
        r = t["astar_batch"](t["grids"], t["starts"], t["goals"], heuristics=h, diagonal="squeeze")
        base = t["base"]
        ok = r.found & base.found
        if not ok.any():
            return {}
        exp_ratio = float(np.mean(r.expansions[ok] / np.maximum(base.expansions[ok], 1)))
        cost_ratio = float(np.mean(r.cost[ok] / np.maximum(base.cost[ok], 1e-12)))
        return {"expansions_ratio": exp_ratio, "cost_ratio": cost_ratio}


def _truncate_metrics(path: Path, step: int) -> None:
    # A killed run may have logged past its last checkpoint; those lines will be logged again.
    if not path.exists():
        return
    keep = []
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue  # a line torn by the kill
        if rec.get("step", 0) <= step:
            keep.append(line)
    path.write_text("".join(k + "\n" for k in keep))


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
    stopper = _GracefulStop().__enter__()
    try:
        if cfg.batch_size % dd.world:
            raise InputError(f"batch_size={cfg.batch_size} is not divisible by the world size {dd.world}")
        local_bs = cfg.batch_size // dd.world
        ckpt = None
        if cfg.resume and ckpt_path.exists():
            ckpt = torch.load(ckpt_path, map_location="cpu", weights_only=True)
            old = TrainConfig.from_dict(json.loads(ckpt["config_json"]))
            diff = [f.name for f in fields(TrainConfig) if f.name not in RUN_CONTROL_FIELDS
                    and getattr(old, f.name) != getattr(cfg, f.name)]
            if diff:
                raise InputError(f"{ckpt_path}: --resume with a different recipe: "
                                 + ", ".join(f"{k}={getattr(cfg, k)!r} (checkpoint {getattr(old, k)!r})"
                                             for k in diff))
            if ckpt["world"] != dd.world:
                raise InputError(f"{ckpt_path}: saved with world size {ckpt['world']}, resuming with "
                                 f"{dd.world}")
        elif cfg.resume and dd.main:
            _log(f"no checkpoint at {ckpt_path}; starting fresh")
        if dd.main:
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
        net = model
        if dd.enabled:
            net = torch.nn.parallel.DistributedDataParallel(
                model, device_ids=[device.index] if device.type == "cuda" else None)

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
            mod = net if update else model
            x = x.to(device, non_blocking=True)
            y = y.to(device, non_blocking=True)
            m = m.to(device, non_blocking=True)
            if use_cl:
                x = x.contiguous(memory_format=torch.channels_last)
            with autocast_context(device, cfg.bf16):
                pred = mod(x)[:, 0]
            loss = masked_l2(pred, y, m, cfg.no_mask)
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
            return loss.detach(), gn

        validator = _Validator(cfg, device) if dd.main else None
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
            total_steps, fit_info = planned, {}
            if cfg.time_budget_s is not None and cfg.budget_mode == "fit":
                total_steps, fit_info = _fit_to_budget(cfg, dd, step_fn, train_ds, batches_from(0), workers,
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

        def elapsed() -> float:
            return elapsed_prev + (time.perf_counter() - run_t0)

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
                }, ckpt_path)

        def weights_meta(val: dict) -> dict:
            recipe = {k: v for k, v in cfg.to_dict().items() if k not in RUN_CONTROL_FIELDS}
            return {"training": {"recipe": recipe,
                                 "lr": lr, "total_steps": total_steps, "world": dd.world},
                    "samples_seen": samples_seen, "step": step, "val_loss": val.get("val_loss"),
                    "val": val, "wall_time_s": elapsed(), "warm_start": cfg.warm_start,
                    "license": "MIT" + (" (warm start: TransPath weights, MIT, see LICENSE-transpath)"
                                        if cfg.warm_start else ""),
                    "attribution": "upathfinder" + ("; initial weights TransPath (Kirilenko et al., AAAI 2023)"
                                              if cfg.warm_start else "")}

        def validate() -> dict:
            nonlocal best
            val = {}
            if dd.main and validator is not None:
                t0 = time.perf_counter()
                val = validator(model)
                val["val_time_s"] = time.perf_counter() - t0
                if val.get("val_loss") is not None and val["val_loss"] < best:
                    best = val["val_loss"]
                    save_model(model, out / "best", weights_meta(val))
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
        if step == 0 and ckpt is None:
            last_val = validate()
        while step < total_steps:
            loader = _loader(train_ds, batches_from(step), workers, pin)
            for x, y, m in loader:
                loss, _ = step_fn(x, y, m, update=True)
                step += 1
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
                if step % cfg.val_every_steps == 0 and step < total_steps:
                    last_val = validate()
                    if last_val.get("val_loss") is not None:
                        bar.set_postfix(loss=f"{float(loss):.4g}", val=f"{last_val['val_loss']:.4g}",
                                        refresh=False)
                now = time.perf_counter()
                flags = [float(now - last_ckpt_t >= cfg.checkpoint_every_s),
                         float(cfg.time_budget_s is not None and elapsed() >= cfg.time_budget_s),
                         float(stopper.hit)]
                flags = dd.broadcast_flags(flags)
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
        last_val = validate() if (step == total_steps or stop_reason != "done") else last_val
        save_ckpt()
        if dd.main:
            save_model(model, out / "last", weights_meta(last_val))
            if not (out / "best.safetensors").exists():
                save_model(model, out / "best", weights_meta(last_val))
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


def _fit_to_budget(cfg, dd, step_fn, ds, batches, workers, pin, validator, model, planned, t_start, device):
    """Time forward/backward passes (no update, RNG restored) and size total steps to the time budget."""
    rng = _rng_state(device)
    warm, timed = 2, []
    limit_s = min(60.0, 0.03 * cfg.time_budget_s)
    loader = _loader(ds, batches[: warm + 50], workers, pin)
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
        _log(f"measured {step_s:.3f} s/step (median of {len(timed)}), validation {val_s:.1f} s: "
             f"{fit} steps fit the {cfg.time_budget_s:.0f} s budget; schedule = {total} steps")
    return total, info
