"""The budget curve: planning metrics on the probe suite against samples seen, from training runs' metrics logs.

Reads ``training/<run>/metrics.jsonl`` (the ``val`` events a run with ``--probe-suite`` writes), draws
``docs/img/training_curves.png`` (optimal found, cost ratio and expansions ratio against samples seen, with the WA*
curve's optimal-found and cost values at each checkpoint's expansions ratio, and the optimal-found margin over
that curve; the untrained step-0 point is left out of the figure) and prints a Markdown table of every
checkpoint (for docs/models.md).

Usage::

    python scripts/analysis/training_curves.py [training/run-a training/run-b ...] [--out docs/img/training_curves.png]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def read_run(run: Path) -> list[dict]:
    """The probe records of one run, in step order (a resumed run's log holds each step once)."""
    recs = []
    for line in (run / "metrics.jsonl").read_text().splitlines():
        try:
            r = json.loads(line)
        except ValueError:
            continue
        if r.get("event") == "val" and "plan" in r:
            recs.append(r)
    return sorted({r["step"]: r for r in recs}.values(), key=lambda r: r["step"])


def table(runs: dict[str, list[dict]]) -> str:
    head = ("| run | samples seen | training wall time, min | val loss | optimal found, % | WA* there, % "
            "| cost ratio, % | WA* there, % | expansions ratio, % | above the frontier |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|"]

    def pct(x):
        return "—" if x is None else f"{100 * x:.2f}"

    for name, recs in runs.items():
        for r in recs:
            p = r["plan"]
            lines.append(f"| {name} | {r['samples']:,} | {r['elapsed_s'] / 60:.0f} | {r['val_loss']:.4f} | "
                         f"{pct(p['optimal_found'])} | {pct(p['wastar_optimal_found'])} | "
                         f"{pct(p['cost_ratio_mean'])} | {pct(p['wastar_cost_ratio'])} | "
                         f"{pct(p['exp_ratio_mean'])} | {'yes' if p['above'] else 'no'} |")
    return "\n".join(lines)


def probe_desc(run: Path) -> str:
    """Which tasks a run's probe planned, from its config.json (runs before ``probe_tasks`` probed the first N)."""
    try:
        t = json.loads((run / "config.json").read_text())["train"]
    except (OSError, ValueError, KeyError):
        return "unknown probe"
    return f"{t.get('probe_suite')}, {t.get('probe_tasks', 'first')} {t.get('probe_per_topology')} tasks per topology"


def plot(runs: dict[str, list[dict]], out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from upathfinder.io.atomic import atomic_open

    # The untrained net (2% optimal, ~125% cost) would set the axes' scale; its numbers stay in the table.
    runs = {k: [r for r in v if r["samples"] > 0] for k, v in runs.items()}
    fig, axes = plt.subplots(1, 4, figsize=(19, 4.2))
    keys = [("optimal_found", "wastar_optimal_found", "optimal found, %"),
            ("cost_ratio_mean", "wastar_cost_ratio", "cost ratio, %"),
            ("exp_ratio_mean", None, "expansions ratio, %")]
    for k, (key, wkey, label) in enumerate(keys):
        ax = axes[k]
        for i, (name, recs) in enumerate(runs.items()):
            color = f"C{i}"
            xs = [r["samples"] for r in recs]
            ax.plot(xs, [100 * r["plan"][key] for r in recs], "o-", color=color, label=name, ms=4)
            if wkey:
                ws = [(r["samples"], r["plan"][wkey]) for r in recs if r["plan"][wkey] is not None]
                if ws:
                    ax.plot([w[0] for w in ws], [100 * w[1] for w in ws], "--", color=color, alpha=0.6)
        ax.set_xlabel("training samples seen")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[2].axhline(100, color="grey", lw=0.8)
    ax = axes[3]
    for i, (name, recs) in enumerate(runs.items()):
        m = [(r["samples"], 100 * (r["plan"]["optimal_found"] - r["plan"]["wastar_optimal_found"])) for r in recs
             if r["plan"]["wastar_optimal_found"] is not None]
        ax.plot([a for a, _ in m], [b for _, b in m], "o-", color=f"C{i}", ms=4, label=name)
    ax.axhline(0, color="grey", lw=0.8)
    ax.set_xlabel("training samples seen")
    ax.set_ylabel("optimal found minus WA* there, points")
    ax.set_title("above the curve on optimal found when > 0", fontsize=9)
    ax.grid(alpha=0.3)
    axes[0].set_title("dashed: WA* at the same expansions ratio", fontsize=9)
    axes[3].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Planning metrics on the probe during training ({title})")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(out, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="*", type=Path, help="run folders (default: every training/*/ with a log)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "training_curves.png")
    a = ap.parse_args()
    dirs = a.runs or sorted(p.parent for p in (ROOT / "training").glob("*/metrics.jsonl"))
    runs = {d.name: read_run(d) for d in dirs}
    runs = {k: v for k, v in runs.items() if v}
    if not runs:
        print("no probe records found", file=sys.stderr)
        return 1
    probes = {probe_desc(d) for d in dirs if d.name in runs}
    plot(runs, a.out, probes.pop() if len(probes) == 1 else "the probe tasks differ between runs: compare within one")
    print(table(runs))
    print(f"\nwrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
