"""How far the coarse heuristic exceeds h*: per map, the largest h - h* and h / h* over the free cells that reach
the goal (UPF-64 / UPF-128 probe tasks and the native-size generated maze, room and random maps)."""

from __future__ import annotations

import sys

import numpy as np

sys.path.insert(0, "experiments/coarse_native")
import tasksets  # noqa: E402

from upathfinder.core.coarse import coarse_heuristic  # noqa: E402
from upathfinder.core.dijkstra import dijkstra  # noqa: E402

for name, tasks, rule in (("upf64", tasksets.upf_probe(64, 20), "squeeze"),
                          ("upf128", tasksets.upf_probe(128, 5), "squeeze"),
                          ("gen", tasksets.generated(per_map=1), "nocut")):
    diff, ratio, over = [], [], []
    for _, g, _, t in tasks:
        h = coarse_heuristic(g, t, rule)
        hs = dijkstra(g, t, rule)
        m = np.isfinite(hs) & (hs > 0)
        diff.append(float((h[m] - hs[m]).max()))
        ratio.append(float((h[m] / hs[m]).max()))
        over.append(float((h[m] > hs[m] + 1e-9).mean()))
    print(f"{name:7s} maps {len(tasks):4d}: max h - h* {max(diff):6.2f} (median over maps {np.median(diff):5.2f}); "
          f"max h / h* {max(ratio):5.3f}; cells with h > h*: {100 * np.mean(over):.1f}% (mean over maps)")
