"""``upathfinder train``: train the cf network (UPath by default; ``--no-skips`` = TransPath) on generated maps.

Defaults are the paper recipe (beta-figures 64x64, 512,000 samples, 50 epochs, batch 512, Adam + OneCycle max
lr 8e-3, grad clip 1.0). Without ``--lr`` the max lr is scaled with the batch, ``8e-3 * min(1, batch / 512)``.
With ``--time-budget`` the schedule is sized to the budget from the measured step time (``--budget-mode fit``,
default) or the run just stops there (``stop``); either way the budget is a cap: the run ends within one step
plus one validation of it. Without a budget, a recipe that would take over an hour says so after two steps.
Distributed: ``torchrun --nproc-per-node N -m upathfinder.cli.main train ...``.

Example:
    upathfinder train --data beta-figures --size 64 --warm-start transpath --skip-gate --batch-size 64 --lr 1e-3 \\
        --time-budget 3600 --out runs/upath64
"""

from __future__ import annotations

import argparse

__all__ = ["register", "run", "config_from_args"]

# dest -> TrainConfig field, for options whose name differs from the field.
_RENAME = {"workers": "num_workers", "checkpoint_every": "checkpoint_every_s", "val_every": "val_every_steps",
           "log_every": "log_every_steps", "time_budget": "time_budget_s"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the cf network (resumable, CPU/CUDA/DDP)",
                       description=__doc__.split("\n\nExample")[0],
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       argument_default=argparse.SUPPRESS)
    d = p.add_argument_group("data")
    d.add_argument("--data", help="map generator, or a comma list mixed in equal shares, e.g. "
                                  "uniform,beta,beta-figures (default beta-figures)")
    d.add_argument("--size", type=int, help="map side (default 64)")
    d.add_argument("--samples", type=int, help="distinct training items per epoch (default 512000)")
    d.add_argument("--val-samples", type=int, help="validation items (default 1024)")
    d.add_argument("--seed", type=int, help="seed of data, order, init, dropout (default 0)")
    o = p.add_argument_group("optimisation")
    o.add_argument("--epochs", type=int, help="epochs (default 50)")
    o.add_argument("--batch-size", type=int, help="global batch size (default 512)")
    o.add_argument("--lr", type=float, help="OneCycle max lr (default 8e-3 * min(1, batch/512))")
    o.add_argument("--optimizer", choices=["adam", "adamw"], help="default adam")
    o.add_argument("--weight-decay", type=float, help="default 0")
    o.add_argument("--pct-start", type=float, help="OneCycle warm-up fraction (default 0.3)")
    o.add_argument("--grad-clip", type=float, help="max gradient norm, 0 = off (default 1.0)")
    o.add_argument("--max-steps", type=int, help="cap on optimizer steps (schedule sized to it)")
    o.add_argument("--time-budget", type=float, metavar="S",
                   help="cap on the run's wall time in seconds, set-up included (summed over resumes): no step or "
                        "validation starts after it, so the run ends within one step plus one validation of it")
    o.add_argument("--budget-mode", choices=["fit", "stop"],
                   help="fit (default): size the schedule to the budget; stop: only stop at the budget")
    m = p.add_argument_group("model")
    m.add_argument("--no-skips", dest="skips", action="store_false", help="TransPath (no skip connections)")
    m.add_argument("--skip-gate", action="store_true", help="zero-initialised learnable scalar per skip")
    m.add_argument("--no-mask", action="store_true", help="ablation: plain MSE over all cells")
    m.add_argument("--loss", choices=["l2", "l2+inv-cf", "l2-asym"],
                   help="l2 (default, the paper's) | l2+inv-cf: half weighted by 1/max(cf*, 0.05) | l2-asym: "
                        "under-predicted cf (h too high) weighs --asym-weight times more")
    m.add_argument("--asym-weight", type=float, help="weight of an under-predicted cf in l2-asym (default 4)")
    m.add_argument("--octile-plane", action="store_true",
                   help="extra input plane: octile distance to the goal (computed inside the net)")
    m.add_argument("--ema-decay", type=float,
                   help="weight averaging for validation and the saved weights (default 0 = off)")
    m.add_argument("--warm-start", help="'transpath' or a weights path")
    m.add_argument("--hidden", type=int, help="width (default 64)")
    m.add_argument("--stages", type=int, help="down/up stages (default log2(size/8))")
    m.add_argument("--attn-blocks", type=int, help="transformer blocks (default 4)")
    m.add_argument("--heads", type=int, help="attention heads (default 4)")
    m.add_argument("--dropout", type=float, help="dropout (default 0.15)")
    r = p.add_argument_group("run")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    r.add_argument("--device", help="cpu | cuda | cuda:N | auto (default auto)")
    r.add_argument("--bf16", dest="bf16", action="store_true",
                   help="bf16 autocast (default: on where native, i.e. GPUs and CPUs with AMX or AVX512-BF16)")
    r.add_argument("--no-bf16", dest="bf16", action="store_false", help="fp32 even where bf16 is native")
    r.add_argument("--channels-last", dest="channels_last", action="store_true",
                   help="channels_last memory format (default: on for CUDA, off for CPU)")
    r.add_argument("--no-channels-last", dest="channels_last", action="store_false",
                   help="keep NCHW contiguous tensors")
    r.add_argument("--workers", type=int, help="DataLoader workers (default: cuda all cores but one, cpu 0)")
    r.add_argument("--threads", type=int, help="torch CPU threads (default: torch's choice)")
    r.add_argument("--compile", action="store_true",
                   help="torch.compile the training steps (measured 1.27x on an AMX CPU; a minute or two to compile)")
    r.add_argument("--checkpoint-every", type=float, metavar="S",
                   help="seconds between checkpoints (default 120)")
    r.add_argument("--val-every", type=int, metavar="STEPS", help="steps between validations (default 500)")
    r.add_argument("--log-every", type=int, metavar="STEPS",
                   help="steps between metrics records (default 10)")
    r.add_argument("--eval-tasks", type=int,
                   help="planning-metric tasks at each validation (default 32, 0 = off)")
    r.add_argument("--probe-suite", help="planning probe at every validation on this suite (e.g. upf64)")
    r.add_argument("--probe-per-topology", type=int, help="probe tasks per topology (default 100)")
    r.add_argument("--probe-min-saving", type=float,
                   help="best-plan ranks only checkpoints saving this share of A*'s expansions (default 0.03)")
    r.add_argument("--probe-tasks", choices=["first", "last"],
                   help="which tasks of each topology the probe plans: last (default; disjoint from the reports' "
                        "first-N slices) or first")
    r.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace):
    """Build a :class:`upathfinder.nn.train.TrainConfig` from parsed options (unset options keep the defaults)."""
    from upathfinder.nn.train import TrainConfig

    kw = {k: v for k, v in vars(args).items() if k not in ("func", "command")}
    kw = {_RENAME.get(k, k): v for k, v in kw.items()}
    return TrainConfig(**kw)


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from upathfinder.cli.common import output_dir

    output_dir(args.out, "--out")  # before torch loads: an --out that is a file fails in a blink
    from upathfinder.nn.train import train

    summary = train(config_from_args(args))
    print(json.dumps(summary), file=sys.stdout)
    return 0
