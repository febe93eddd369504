"""Rebuild the bundled map sources in ``src/upathfinder/data/`` from the shared extraction (maintainers only).

A release tool, not part of the package (the wheel ships the data, not this script). Usage, from the repository
root::

    python scripts/release/make_bundle.py /work/shared/data

Each output ``.npz`` holds bit-packed boolean maps (``np.packbits`` along the flattened map, True = obstacle)
with their shapes, so the package stays small. Only what the UPF topologies need is kept (held-out splits
where the source has splits); see ATTRIBUTION.md for sources and licenses.
"""

from __future__ import annotations

import gzip
import hashlib
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[2] / "src" / "upathfinder" / "data"
HOUSE_CM_PER_PX = 2  # stored resolution of the HouseExpo plans (source: 1 cm/px)


def _pack(maps: list[np.ndarray]) -> dict[str, np.ndarray]:
    shapes = np.array([m.shape for m in maps], dtype=np.int32)
    packed = [np.packbits(m.astype(bool).ravel()) for m in maps]
    offsets = np.cumsum([0] + [p.size for p in packed]).astype(np.int64)
    return {"bits": np.concatenate(packed), "offsets": offsets, "shapes": shapes}


def _save(path: Path, arrays: dict[str, np.ndarray]) -> None:
    np.savez_compressed(path, **arrays)
    print(f"{path.name}: {path.stat().st_size / 1e6:.2f} MB")


def main(src: Path) -> None:
    bg = np.load(src / "movingai_bg512" / "bg512.npz")
    _save(HERE / "bg512.npz", {**_pack(list(bg["maps"])), "names": bg["names"], "sha256": bg["sha256"]})

    st = np.load(src / "movingai_street" / "street.npz")
    out: dict[str, np.ndarray] = {}
    for res in (256, 512):
        names = st[f"names_{res}"]
        keep = np.array([n.split("_")[1] == "2" for n in names])  # variant _2 = Neural A*'s test split
        for key, arr in _pack(list(st[f"maps_{res}"][keep])).items():
            out[f"{key}_{res}"] = arr
        out[f"names_{res}"] = names[keep]
        out[f"sha256_{res}"] = st[f"sha256_{res}"][keep]
    _save(HERE / "street.npz", out)

    he = np.load(src / "houseexpo" / "houseexpo_subset100_1cm.npz")
    test = set(gzip.open(src / "houseexpo" / "map_id_test_10538.txt.gz", "rt").read().split())
    ids = [i for i in he["ids"] if i in test]
    plans = []
    f = HOUSE_CM_PER_PX
    for i in ids:
        m = he[f"map_{i}"]
        h, w = -(-m.shape[0] // f) * f, -(-m.shape[1] // f) * f
        pad = np.ones((h, w), dtype=bool)  # outside the house is obstacle
        pad[: m.shape[0], : m.shape[1]] = m
        plans.append(pad.reshape(h // f, f, w // f, f).any(axis=(1, 3)))  # any-obstacle keeps walls
    _save(HERE / "houseexpo.npz", {**_pack(plans), "ids": np.array(ids), "cm_per_px": np.int64(f)})

    mp = np.load(src / "mp_tmp" / "mp_032_neural_astar.npz")
    _save(HERE / "mp32_test.npz", {**_pack(list(mp["test_maps"])), "class": mp["test_class"],
                                   "file_id": mp["test_file_id"], "class_names": mp["class_names"]})

    for p in sorted(HERE.glob("*.npz")):
        print(p.name, hashlib.sha256(p.read_bytes()).hexdigest()[:16])


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/data"))
