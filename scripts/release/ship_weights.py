"""Copy a training run's best weights into the package as a shipped model, recording where they came from.

Usage: python scripts/release/ship_weights.py RUN_DIR NAME [--which best|best-plan|last] [--note TEXT]
The sidecar keeps everything training wrote (recipe, samples seen, validation loss, wall time, sha256) and
gains ``name``, ``shipped_from`` and ``note``; the tensors are copied byte for byte.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

WEIGHTS = Path(__file__).resolve().parents[2] / "src" / "upathfinder" / "weights"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("name")
    ap.add_argument("--which", default="best", choices=["best", "best-plan", "last"],
                    help="best = lowest validation loss; best-plan = best planning-probe score; last = end of run")
    ap.add_argument("--note", default="")
    args = ap.parse_args()
    side = json.loads((args.run / f"{args.which}.json").read_text())
    side.update(name=args.name, shipped_from=str(args.run), note=args.note)
    shutil.copyfile(args.run / f"{args.which}.safetensors", WEIGHTS / f"{args.name}.safetensors")
    (WEIGHTS / f"{args.name}.json").write_text(json.dumps(side, indent=2, sort_keys=True) + "\n")
    print(f"shipped {args.name}: {side.get('samples_seen')} samples, val loss {side.get('val_loss')}")


if __name__ == "__main__":
    main()
