"""The structured training families (walls, rooms, corridors, caves, multiscale): the structure each one promises.

Determinism, shapes and both sizes are covered for every registered name by tests/test_maps.py; here each family
is checked for its own property, against beta-figures (the paper's training set) where the property is "more
of X than the old training data has".
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from upathfinder.dataset import LabelledDataset
from upathfinder.errors import InputError
from upathfinder.maps import STRUCTURED, generate, parse_names, structured, training
from upathfinder.maps.resample import half_pool

SEEDS = range(40)


def _longest_run(grid: np.ndarray) -> int:
    """Longest run of blocked cells along any row or column."""
    best = 0
    for lines in (grid, grid.T):
        for line in lines:
            run = 0
            for v in line:
                run = run + 1 if v else 0
                best = max(best, run)
    return best


def test_group_name_and_mixes():
    assert parse_names("structured") == STRUCTURED == ("walls", "rooms", "corridors", "caves", "multiscale")
    ds = LabelledDataset("structured,beta-figures", 32, n=12, seed=0)
    assert [ds.generator_of(i) for i in range(6)] == [*STRUCTURED, "beta-figures"]
    x, y, m = ds.get_batch(range(12))
    assert x.shape == (12, 2, 32, 32) and ((y >= 0) & (y <= 1)).all() and (m.sum(axis=(1, 2)) > 0).all()


@pytest.mark.parametrize("name", STRUCTURED)
def test_small_sizes_refused(name):
    with pytest.raises(InputError, match="map size must be an integer >= 16"):
        generate(name, 8, 0)


def test_walls_are_longer_than_beta_figures_obstacles():
    walls = [_longest_run(generate("walls", 64, s)) for s in SEEDS]
    bf = [_longest_run(generate("beta-figures", 64, s)) for s in SEEDS]
    assert np.median(walls) >= 20 > np.median(bf)


def test_rooms_have_walls_across_the_map_with_doors():
    full = 0
    for s in SEEDS:
        g = generate("rooms", 64, s)
        inner = g[2:-2, 2:-2]  # the optional border would count as a wall across the map
        lines = np.concatenate([inner.mean(axis=1), inner.mean(axis=0)])
        full += bool((lines >= 0.8).any())
    assert full >= 0.9 * len(SEEDS)
    bf = sum(bool((np.concatenate([g.mean(axis=1), g.mean(axis=0)]) >= 0.8).any())
             for g in (generate("beta-figures", 64, s)[2:-2, 2:-2] for s in SEEDS))
    assert bf <= 0.1 * len(SEEDS)


def test_corridors_form_one_connected_network():
    eight = np.ones((3, 3), dtype=int)
    for s in SEEDS:
        g = generate("corridors", 64, s)
        _, n = ndimage.label(~g, structure=eight)
        assert n == 1, f"seed {s}: {n} separate free regions"
        assert 0.05 < (~g).mean() < 0.8


def test_corridors_have_several_widths():
    # the width of a free run across a corridor: count the free runs' lengths along rows on many maps
    lengths = []
    for s in SEEDS:
        g = generate("corridors", 64, s)
        for line in ~g:
            edges = np.flatnonzero(np.diff(np.concatenate([[0], line.astype(int), [0]])))
            lengths += (edges[1::2] - edges[::2]).tolist()
    lengths = np.asarray(lengths)
    assert (lengths == 1).mean() > 0.05 and (lengths >= 4).mean() > 0.2


def test_caves_are_smooth_unlike_noise():
    def stable(g):  # share of cells that equal their own 3x3 majority
        p = np.pad(g, 1, constant_values=True).astype(int)
        s = sum(p[i:i + 64, j:j + 64] for i in range(3) for j in range(3))
        return ((s >= 5) == g).mean()

    caves = [stable(generate("caves", 64, s)) for s in SEEDS]
    beta = [stable(generate("beta", 64, s)) for s in SEEDS]
    assert min(caves) > 0.9 and np.median(beta) < 0.8


def test_multiscale_is_a_downsampled_family_map():
    fns = (structured.walls, structured.rooms, structured.corridors, structured.caves, training.figures)
    for s in range(12):
        rng = np.random.default_rng(s)
        base, factor = int(rng.integers(0, 5)), int(rng.integers(2, 5))
        expected = half_pool(fns[base](64 * factor, rng), (64, 64))
        assert np.array_equal(generate("multiscale", 64, s), expected), s
