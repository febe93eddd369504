"""4-connected search (A*, WA*, Dijkstra, cf) against a plain breadth-first search written here."""

from collections import deque

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import upathfinder
from reference import grid_tasks
from upathfinder.cli.main import main
from upathfinder.core.grid import manhattan
from upathfinder.errors import InputError
from upathfinder.planners import get_planner


def bfs(grid, goal):
    """Steps to ``goal`` over straight moves between free cells (inf where unreachable)."""
    h, w = grid.shape
    d = np.full((h, w), np.inf)
    d[goal] = 0
    q = deque([goal])
    while q:
        r, c = q.popleft()
        for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nr < h and 0 <= nc < w and not grid[nr, nc] and d[nr, nc] == np.inf:
                d[nr, nc] = d[r, c] + 1
                q.append((nr, nc))
    return d


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grid_tasks(20), st.sampled_from(["squeeze", "cut", "nocut"]), st.sampled_from([1.0, 2.0]))
def test_four_connected_astar_dijkstra_and_cf_equal_bfs(task, rule, weight):
    grid, s, t = task
    ref = bfs(grid, t)
    d = upathfinder.dijkstra(grid, t, rule, connectivity=4)  # the diagonal rule does not apply
    assert np.array_equal(d, ref)
    r = upathfinder.astar(grid, s, t, diagonal=rule, weight=weight, connectivity=4)
    assert r.found == np.isfinite(ref[s])
    if r.found:
        steps = np.abs(np.diff(np.array(r.path), axis=0)).sum(axis=1)
        assert (steps == 1).all() and all(not grid[c] for c in r.path)  # straight steps between free cells
        assert r.cost == len(r.path) - 1
        assert r.cost == ref[s] if weight == 1.0 else ref[s] <= r.cost <= weight * ref[s]
    b = upathfinder.astar_batch(grid, np.array([s]), np.array([t]), diagonal=rule, weight=weight, connectivity=4)
    assert (b.cost[0], b.expansions[0]) == (r.cost, r.expansions)
    cf, mask = upathfinder.correction_factor(grid, t, rule, connectivity=4)
    sel = mask & np.isfinite(ref)
    assert np.allclose(cf[sel], manhattan(grid.shape, t)[sel] / ref[sel])


def test_manhattan_heuristic_on_an_open_grid_walks_straight_in():
    g = np.zeros((6, 9), bool)
    r = upathfinder.astar(g, (0, 0), (5, 8), connectivity=4)
    assert r.cost == 13.0 and r.expansions == 13  # h = h* on an empty grid: only path cells are closed


def test_connectivity_is_validated_and_learned_planners_refuse_four():
    g = np.zeros((3, 3), bool)
    with pytest.raises(InputError, match="connectivity must be 4 or 8, got 6"):
        upathfinder.astar(g, (0, 0), (2, 2), connectivity=6)
    for name in ("upath", "transpath", "bounded:1.1", "focal:1.1", "jps", "flowfield"):
        with pytest.raises(InputError, match=f"planner '{name}' searches 8-connected grids only"):
            get_planner(name).check_rules("nocut", 4)
    get_planner("wastar:2").check_rules("nocut", 4)


def test_cli_plan_four_connected(tmp_path, capsys):
    import json

    grid = np.zeros((10, 10), dtype=bool)
    grid[np.arange(10), 9 - np.arange(10)] = True  # an anti-diagonal wall: closed to 4-connected moves too
    grid[4, 5] = False  # one straight gap
    upathfinder.write_map(tmp_path / "m.map", grid)
    task = ["plan", str(tmp_path / "m.map"), "--start", "0,0", "--goal", "9,9", "--connectivity", "4"]
    assert main([*task, "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert (j["cost"], j["connectivity"]) == (bfs(grid, (9, 9))[0, 0], 4)
    assert main(task) == 0
    assert "; 4-connected;" in capsys.readouterr().out
    assert main([*task, "--planner", "upath"]) == 2
    assert "searches 8-connected grids only" in capsys.readouterr().err
