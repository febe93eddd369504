"""Every setting of a training run, as one typed object with a description per field."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import torch

from upathfinder.errors import InputError
from upathfinder.nn.model import ModelConfig

__all__ = ["TrainConfig", "default_lr", "RUN_CONTROL_FIELDS", "PRECISION_FIELDS", "LOSSES"]


#: Fields that may differ between a run and its resumption (they do not change what is computed).
RUN_CONTROL_FIELDS = frozenset({"out", "resume", "device", "num_workers", "checkpoint_every_s", "progress",
                                "channels_last", "threads", "probe_suite", "probe_per_topology", "probe_tasks",
                                "probe_min_saving",
                                "time_budget_s", "budget_mode", "log_every_steps"})
#: Fields that change the arithmetic but not the recipe: a resumed run may change them (a CPU without native
#: bf16 would run a bf16 recipe ~12x slower); the log records the change, and bit-exact resume ends there.
PRECISION_FIELDS = frozenset({"bf16", "compile"})
LOSSES = ("l2", "l2+inv-cf", "l2-asym")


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
    data: str = _h("map generator of the training and validation data (upathfinder.maps.registry), or a comma "
                   "list mixed in equal shares (item i from the i % k-th name; 'training' = all four)",
                   "beta-figures")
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
    loss: str = _h("'l2' (the paper's masked L2) | 'l2+inv-cf': half that, half an L2 weighted by 1 / max(cf*, "
                   "0.05) over reachable cells (A*'s expansions follow the relative error of h = h_oct / cf) "
                   "| 'l2-asym': cells where cf < cf* (h overestimates: suboptimal paths) weigh asym_weight times more",
                   "l2")
    asym_weight: float = _h("weight of an under-predicted cf in the 'l2-asym' loss (gradient descent "
                            "settles at the w / (1 + w) expectile of cf*)", 4.0)
    octile_plane: bool = _h("extra input plane: octile distance to the goal / max(H, W), computed in the net", False)
    ema_decay: float = _h("exponential moving average of the weights (0 = off); validation, the planning probe "
                          "and the saved weights use the average", 0.0)
    warm_start: str | None = _h("None | 'transpath' | a weights path: initial weights (skip gates at 0)",
                                None)
    bf16: bool | None = _h("bf16 autocast (CUDA AMP / CPU autocast); None = auto: on for CUDA GPUs with bf16 and CPUs "
                           "with AMX / AVX512-BF16 (faster there, docs/benchmarks.md), off elsewhere (emulated: "
                           "~12x slower)", None)
    compile: bool = _h("torch.compile the network for the training steps (inductor; needs a C++ compiler on CPU): "
                       "measured 1.27x samples/s on an AMX CPU at 2 threads (docs/benchmarks.md), after a one-off "
                       "compile of a minute or two; validation and the probe run the plain module", False)
    threads: int | None = _h("torch CPU threads (None = torch's default); resume bit for bit needs the same count",
                             None)
    probe_suite: str | None = _h("planning probe at every validation: a suite name or file (e.g. upf64); None = off",
                                 None)
    probe_per_topology: int = _h("tasks per topology of the probe suite (100 on UPF = 1,000 tasks: with 20 the WA* "
                                 "curve itself read 6-12 points off the 2,000-task milestone set)", 100)
    probe_tasks: str = _h("'last': the last probe_per_topology tasks of each topology, disjoint from the first-N "
                          "slices the reports evaluate (so choosing a checkpoint does not look at them); 'first': "
                          "the first N (runs written before this field)", "last")
    probe_min_saving: float = _h("a checkpoint ranks for best-plan only when it saves at least this share of A*'s "
                                 "expansions on the probe: at A*'s end of the WA* curve the optimal-found margin is "
                                 "noise-sized, and a net that only matches A* is slower than A* (session 2 ranked "
                                 "a 99.5%-expansions checkpoint above the default that way)", 0.03)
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
    time_budget_s: float | None = _h("cap on the run's wall time, set-up included (summed over resumes): no step "
                                     "or validation starts after it, so the run ends within one step plus one "
                                     "validation of it", None)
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
        from upathfinder.maps.registry import parse_names

        parse_names(self.data)  # an unknown generator fails here, not after the set-up
        if self.loss not in LOSSES:
            raise InputError(f"TrainConfig: loss={self.loss!r} (use one of {', '.join(LOSSES)})")
        if not 0.0 <= self.ema_decay < 1.0:
            raise InputError(f"TrainConfig: ema_decay={self.ema_decay} must be in [0, 1)")
        if self.threads is not None and self.threads < 1:
            raise InputError(f"TrainConfig: threads={self.threads} must be >= 1")
        if self.probe_tasks not in ("first", "last"):
            raise InputError(f"TrainConfig: probe_tasks={self.probe_tasks!r} (use first or last)")
        if not self.asym_weight > 0:
            raise InputError(f"TrainConfig: asym_weight={self.asym_weight} must be > 0")
        if not 0.0 <= self.probe_min_saving < 1.0:
            raise InputError(f"TrainConfig: probe_min_saving={self.probe_min_saving} must be in [0, 1)")
        if self.probe_per_topology < 1:
            raise InputError(f"TrainConfig: probe_per_topology={self.probe_per_topology} must be >= 1")
        self.model_config()  # fail early on a bad architecture

    def resolved_lr(self) -> float:
        """The OneCycle max lr actually used."""
        if self.lr is not None:
            return float(self.lr)
        return 8e-3 * min(1.0, self.batch_size / 512)

    def resolved_bf16(self, device: torch.device) -> bool:
        """bf16 unless set: on where it is native (CUDA with bf16, CPUs with AMX or AVX512-BF16).

        Example:
            >>> TrainConfig(out="/tmp/x", bf16=False).resolved_bf16(torch.device("cpu"))
            False
        """
        if self.bf16 is not None:
            return bool(self.bf16)
        if device.type == "cuda":
            return bool(torch.cuda.is_bf16_supported())
        from upathfinder.nn.infer import cpu_has_native_bf16

        return bool(cpu_has_native_bf16())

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
                           norm_groups=min(32, self.hidden), octile_plane=self.octile_plane)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise InputError(f"TrainConfig: unknown key(s) {unknown}")
        # Runs written before probe_tasks existed probed the first N tasks; keep their curves comparable.
        return cls(**{"probe_tasks": "first", **d})


def default_lr(batch_size: int) -> float:
    """``8e-3 * min(1, batch_size / 512)``.

    Example:
        >>> default_lr(128)
        0.002
    """
    return 8e-3 * min(1.0, batch_size / 512)
