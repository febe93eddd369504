"""Ship a bundled model composed with the coarse planner: the same tensors, cf times the coarse cf.

Usage: python scripts/release/ship_coarse.py SOURCE NAME [--factor 2] [--iters 128] [--rule open|linked] [--note TEXT]

The tensors are copied byte for byte (mode 'product' adds no parameter, ``upathfinder.nn.coarse``); the sidecar
is the source's, with the architecture's ``coarse_factor`` / ``coarse_mode`` / ``coarse_iters`` / ``coarse_rule``
set and ``name``, ``coarse_of`` (the source) and ``note`` added. Nothing is trained: what the composition does is
measured in
docs/models.md ("Session 6", "Session 7").
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

WEIGHTS = Path(__file__).resolve().parents[2] / "src" / "upathfinder" / "weights"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", help="a bundled weights stem (not an alias)")
    ap.add_argument("name")
    ap.add_argument("--factor", type=int, default=2)
    ap.add_argument("--iters", type=int, default=128)
    ap.add_argument("--rule", default="open", choices=("open", "linked"))
    ap.add_argument("--note", default="")
    a = ap.parse_args()
    src = WEIGHTS / f"{a.source}.safetensors"
    if not src.exists():
        print(f"ship_coarse: {src} not found", file=sys.stderr)
        return 2
    side = json.loads(src.with_suffix(".json").read_text())
    side["architecture"].update(coarse_factor=a.factor, coarse_mode="product", coarse_iters=a.iters,
                                coarse_rule=a.rule)
    side.update(name=a.name, coarse_of=a.source, note=a.note)
    sys.path.insert(0, str(WEIGHTS.parents[1]))
    from upathfinder.nn.model import ModelConfig

    ModelConfig.from_dict(side["architecture"])  # refuse a bad factor before writing anything
    shutil.copyfile(src, WEIGHTS / f"{a.name}.safetensors")
    (WEIGHTS / f"{a.name}.json").write_text(json.dumps(side, indent=2, sort_keys=True) + "\n")
    print(f"shipped {a.name}: tensors of {a.source}, coarse factor {a.factor}, rule {a.rule}, {a.iters} rounds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
