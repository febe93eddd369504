"""The off-UPF check's maps (scripts/analysis/offupf.py): what each family claims to make, and a pure function of
its seed. The claims behind docs/models.md's off-UPF table rest on these maps being what they are called."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from reference import scipy_dijkstra

_PATH = Path(__file__).resolve().parents[1] / "scripts" / "analysis" / "offupf.py"


@pytest.fixture(scope="module")
def offupf():
    spec = importlib.util.spec_from_file_location("offupf", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _has_free_square(free: np.ndarray, k: int) -> bool:
    """Whether some k x k window is all free."""
    w = np.lib.stride_tricks.sliding_window_view(free, (k, k))
    return bool(w.all(axis=(2, 3)).any())


@pytest.mark.parametrize("width", [1, 2, 4])
def test_maze_corridors_have_the_width_they_are_named_for(offupf, width):
    for seed in range(5):
        free = ~offupf.maze(np.random.default_rng(seed), width)
        assert free.shape == (offupf.SIZE, offupf.SIZE)
        assert _has_free_square(free, width)
        # A corridor of width w holds a w x w free square; a wider one would mean a wall of the maze is missing
        # (junctions and turns are w x w too: the walls between cells are one cell thick and never carved
        # beside each other).
        assert not _has_free_square(free, width + 1)


@pytest.mark.parametrize("side", [8, 16])
def test_rooms_have_one_cell_walls_every_side_plus_one(offupf, side):
    g = offupf.rooms(np.random.default_rng(1), side)
    rows = np.flatnonzero(g.mean(axis=1) > 0.7)  # a wall row is blocked but for its doors
    assert rows.size >= offupf.SIZE // (side + 1) - 1
    assert np.all(np.diff(rows) == side + 1)
    free = ~g
    assert _has_free_square(free, side) and not _has_free_square(free, side + 1)


def test_build_is_a_pure_function_of_seed_and_its_costs_are_exact(offupf):
    a, b, c = offupf.build(2, 0), offupf.build(2, 0), offupf.build(2, 1)
    assert len(a) == 2 * len(offupf.families())
    assert np.array_equal(a.maps, b.maps) and np.array_equal(a.starts, b.starts) and np.array_equal(a.goals, b.goals)
    assert not np.array_equal(a.maps, c.maps)
    assert set(a.topologies) == set(offupf.families())
    for i in range(0, len(a), 5):
        h = scipy_dijkstra(a.maps[i], tuple(a.goals[i]))
        assert h[tuple(a.starts[i])] == pytest.approx(a.cost[i], rel=1e-9)


def test_real_crops_are_windows_of_the_given_maps(offupf, tmp_path):
    rng = np.random.default_rng(0)
    stack = rng.random((3, 100, 90)) < 0.3
    np.savez(tmp_path / "city.npz", maps_100=stack, names_100=np.array(["a", "b", "c"]), small=stack[:, :10, :10])
    fam = offupf.real_families([str(tmp_path / "city.npz")])
    assert list(fam) == ["crop-city-100"]  # string arrays and maps smaller than a window are not families
    for _ in range(5):
        w = fam["crop-city-100"](rng)
        assert w.shape == (offupf.SIZE, offupf.SIZE)
        hits = [(k, r, c) for k in range(3) for r in range(100 - offupf.SIZE + 1) for c in range(90 - offupf.SIZE + 1)
                if np.array_equal(stack[k, r:r + offupf.SIZE, c:c + offupf.SIZE], w)]
        assert hits
