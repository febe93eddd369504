"""Map generators: determinism, shapes, statistics, structure, and the bundled sources."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage, stats

from upathfinder.errors import InputError
from upathfinder.maps import procedural, resample, training
from upathfinder.maps.external import load_source
from upathfinder.maps.registry import NAMES, TRAINING, UPF, as_rng, generate, get_generator, parse_names

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


# ---------------------------------------------------------------------------------------------- registry
def test_registry_names():
    assert UPF == ("baldurs_gate", "dcaffo", "houseexpo", "masked_pyramid", "prim_maze", "street", "perlin",
                   "recursive_division", "rotational_symmetry", "tmp")
    assert TRAINING == ("uniform", "beta", "figures", "beta-figures")
    assert "beta-figures-salt" in NAMES
    assert parse_names("upf") == UPF
    assert parse_names("tmp, perlin,tmp") == ("tmp", "perlin")


def test_unknown_generator_lists_valid_names():
    with pytest.raises(InputError, match="unknown map generator 'nope'.*beta-figures.*tmp"):
        get_generator("nope")
    with pytest.raises(InputError, match="unknown map generator 'bogus'"):
        parse_names("perlin,bogus")


def test_int_seed_equals_generator():
    a = generate("beta", 64, 5)
    b = get_generator("beta")(64, np.random.default_rng(5))
    assert np.array_equal(a, b)
    with pytest.raises(InputError):
        as_rng(1.5)


# ---------------------------------------------------------------------------------- every generator
@pytest.mark.parametrize("name", NAMES)
def test_shape_dtype_determinism(name):
    for size in (64, 128):
        a = generate(name, size, 11)
        assert a.shape == (size, size) and a.dtype == np.bool_
        assert a.tobytes() == generate(name, size, 11).tobytes()
        assert (~a).any(), "a map needs free cells"
    others = [generate(name, 64, s) for s in (12, 13, 14)]
    assert any(not np.array_equal(generate(name, 64, 11), o) for o in others)


# ------------------------------------------------------------------------------------------ training
def test_uniform_density():
    d = np.array([generate("uniform", 64, s).mean() for s in range(30)])
    assert abs(d.mean() - 0.5) < 0.005
    assert d.std() < 0.02


def test_beta_density_follows_beta22():
    d = np.array([generate("beta", 64, s).mean() for s in range(400)])
    # the per-map density is theta plus binomial noise (sd <= 0.008): indistinguishable from Beta(2, 2) here
    assert stats.kstest(d, stats.beta(2, 2).cdf).pvalue > 1e-3
    assert abs(d.mean() - 0.5) < 0.03


def test_figures_area_and_shapes():
    dens = np.array([generate("figures", 64, s).mean() for s in range(200)])
    area = dens * 4096
    # nominal U(750, 1500) minus overlap and border clipping
    assert 500 < area.mean() < 1300
    assert area.max() <= 1600
    big = np.array([generate("figures", 128, s).mean() for s in range(50)])
    assert abs(big.mean() - dens.mean()) < 0.05  # the area scales with the map


def test_figures_kernel_shapes():
    out = np.zeros((40, 40), bool)
    training._draw_shapes(out, np.array([0]), np.array([20.0]), np.array([20.0]), np.array([25.0]), 2)
    assert out.sum() == 25 and out[18:23, 18:23].all()  # 5x5 square
    out[:] = False
    training._draw_shapes(out, np.array([2]), np.array([20.0]), np.array([20.0]), np.array([36.0]), 2)
    assert out.sum() == 36 and out.sum(axis=0).max() == 10  # plus with 10-cell arms of thickness 2
    out[:] = False
    training._draw_shapes(out, np.array([1]), np.array([20.0]), np.array([20.0]), np.array([100.0]), 2)
    assert 85 <= out.sum() <= 115


def test_beta_figures_is_figures_and_noise():
    for s in range(20):
        fig = generate("figures", 64, s)
        bf = generate("beta-figures", 64, s)
        salt = generate("beta-figures-salt", 64, s)
        assert not (bf & ~fig).any()          # AND: only figure cells
        assert not (fig & ~salt).any()        # OR: every figure cell
    d = np.array([generate("beta-figures-salt", 64, s).mean() for s in range(50)])
    f = np.array([generate("figures", 64, s).mean() for s in range(50)])
    assert np.allclose(d, f + 0.15 * (1 - f), atol=0.03)


# ------------------------------------------------------------------------------------------ procedural
def test_rotational_symmetry():
    for size in (64, 128):
        for s in range(5):
            m = generate("rotational_symmetry", size, s)
            assert np.array_equal(np.rot90(m), m)
    with pytest.raises(InputError, match="even"):
        procedural.rotational_symmetry(63, np.random.default_rng(0))


def _pyramid_layers(m):
    size = m.shape[0]
    period, layers = procedural._pyramid_geometry(size)
    blocked_counts = []
    ring_mask = np.zeros_like(m)
    for i in range(layers):
        d = period * (i + 1) - 1
        e = size - 1 - d
        ring = np.zeros_like(m)
        ring[d, d:e + 1] = ring[e, d:e + 1] = ring[d:e + 1, d] = ring[d:e + 1, e] = True
        gaps = [(d, d + 1), (d + 1, e), (e, e - 1), (e - 1, d)]
        gap_mask = np.zeros_like(m)
        for g in gaps:
            gap_mask[g] = True
        assert m[ring & ~gap_mask].all(), f"layer {i}: wall broken outside the gap cells"
        blocked_counts.append(int(sum(m[g] for g in gaps)))
        ring_mask |= ring
    assert not m[~ring_mask].any(), "only the walls are obstacles"
    return layers, blocked_counts


def test_masked_pyramid_layers():
    counts = []
    for size in (64, 128):
        for s in range(60):
            layers, c = _pyramid_layers(generate("masked_pyramid", size, s))
            assert layers == 15
            counts += c
    counts = np.array(counts)
    assert set(counts.tolist()) <= {1, 2, 3}
    frac = [np.mean(counts == k) for k in (1, 2, 3)]
    assert abs(frac[0] - 0.25) < 0.05 and abs(frac[1] - 0.5) < 0.05 and abs(frac[2] - 0.25) < 0.05


def test_prim_maze_structure():
    four = ndimage.generate_binary_structure(2, 1)
    for size in (32, 64):
        for s in range(5):
            m = generate("prim_maze", size, s)
            free = ~m
            # one cell wide: no free 2x2 block
            assert not (free[:-1, :-1] & free[1:, :-1] & free[:-1, 1:] & free[1:, 1:]).any()
            # connected (4-neighbourhood)
            assert ndimage.label(free, structure=four)[1] == 1
            # Prim ran to the end: no blocked cell has exactly one free 4-neighbour
            pad = np.pad(free, 1).astype(int)
            nfree = pad[:-2, 1:-1] + pad[2:, 1:-1] + pad[1:-1, :-2] + pad[1:-1, 2:]
            assert not (m & (nfree == 1)).any()


def test_perlin_matches_independent_smoothing():
    for s in range(5):
        rng = np.random.default_rng(s)
        g = rng.random((64, 64)) < 0.5
        for _ in range(2):
            p = np.pad(g, 1, mode="reflect").astype(int)
            count = sum(p[i:i + 64, j:j + 64] for i in range(3) for j in range(3))
            g = count > 4
        assert np.array_equal(generate("perlin", 64, s), g)
    d = np.mean([generate("perlin", 64, s).mean() for s in range(20)])
    assert 0.45 < d < 0.55


def test_recursive_division_walls():
    for s in range(10):
        m = generate("recursive_division", 64, s)
        # every obstacle lies on a wall line: a row or column run, never an isolated 2x2 block
        assert not (m[:-1, :-1] & m[1:, :-1] & m[:-1, 1:] & m[1:, 1:]).any()
        assert 0.2 < m.mean() < 0.5


# -------------------------------------------------------------------------------------------- dcaffo
DCAFFO_TABLE_64 = {  # README table: mean, sd of the obstacle fraction over 200 maps at 64x64
    (7, .06): (.414, .056), (7, .07): (.311, .052), (7, .08): (.227, .048), (7, .09): (.163, .043),
    (5, .10): (.437, .043), (5, .11): (.374, .045), (5, .12): (.316, .042), (5, .13): (.262, .039),
    (5, .14): (.217, .035)}


def test_dcaffo_against_table():
    assert set(procedural.DCAFFO_COMBOS) == set(DCAFFO_TABLE_64)
    n = 60
    for (k, alpha), (mean, sd) in DCAFFO_TABLE_64.items():
        rng = np.random.default_rng(int(k * 1000 + alpha * 100))
        d = np.array([procedural.dcaffo_map(64, k, alpha, rng).mean() for _ in range(n)])
        assert abs(d.mean() - mean) < 4 * sd / np.sqrt(n) + 0.01, (k, alpha, d.mean())
        assert 0.5 * sd < d.std() < 1.6 * sd, (k, alpha, d.std())


def _opening(m, k):
    se = np.ones((k, k), bool)
    return ndimage.binary_dilation(ndimage.binary_erosion(m, se, border_value=1), se, border_value=0)


def test_dcaffo_structure():
    rng = np.random.default_rng(3)
    for k, alpha in [(5, 0.12), (7, 0.08), (3, 0.37)]:
        m = procedural.dcaffo_map(40, k, alpha, rng)
        assert np.array_equal(_opening(m, k), m)  # opening is idempotent
        h = k // 2
        for r, c in zip(*np.nonzero(m), strict=True):  # brute force: a k x k window, clipped, all obstacle
            ok = False
            for r0 in range(r - k + 1, r + 1):
                for c0 in range(c - k + 1, c + 1):
                    win = m[max(r0, 0):r0 + k, max(c0, 0):c0 + k]
                    if win.all():
                        ok = True
                        break
                if ok:
                    break
            assert ok, (k, r, c, h)


# -------------------------------------------------------------------------------------------- resample
def test_half_pool_rules():
    g = np.zeros((8, 8), bool)
    g[:, 3] = True  # a wall filling a quarter of each 4x4 block: gone at 4x, kept at 2x
    assert not resample.half_pool(g, (2, 2)).any()
    assert resample.half_pool(g, (4, 4))[:, 1].all()
    g = np.zeros((6, 6), bool)
    g[:3, :3] = True
    assert resample.half_pool(g, (4, 4)).sum() == 4  # non-integer ratio: equal-size bins


def test_any_pool_keeps_thin_walls():
    img = np.zeros((200, 200), bool)
    img[:, 101] = True
    img[57, :] = True
    for cell in (1.3, 2.0, 3.7, 9.5):
        out = resample.any_pool_window(img, 0.0, 0.0, cell, int(200 // cell))
        assert out.all(axis=0).sum() == 1  # the vertical wall is exactly one full column
        assert out.all(axis=1).sum() == 1
        assert out.sum(axis=0).min() == 1  # and nothing else is blocked
    assert resample.any_pool_window(img, -50, -50, 1.0, 10).all()  # outside counts as obstacle


# ------------------------------------------------------------------------------------------- external
def test_baldurs_gate_is_a_pooled_rotated_source():
    maps = load_source("bg512")["maps"]
    pooled = [resample.half_pool(m, (64, 64)) for m in maps]
    for s in range(5):
        g = generate("baldurs_gate", 64, s)
        assert any(np.array_equal(g, np.rot90(p, k)) for p in pooled for k in range(4))


def test_tmp_tiles_come_from_test_pool():
    tiles = np.stack(load_source("mp32_test")["maps"])
    keys = {t.tobytes() for t in tiles}
    for size in (64, 128):
        g = generate("tmp", size, 1)
        for r in range(0, size, 32):
            for c in range(0, size, 32):
                assert g[r:r + 32, c:c + 32].tobytes() in keys
    with pytest.raises(InputError, match="multiple of 32"):
        get_generator("tmp")(48, np.random.default_rng(0))


def test_houseexpo_and_street_have_walls_and_space():
    for name in ("houseexpo", "street"):
        d = np.array([generate(name, 64, s).mean() for s in range(30)])
        assert 0.05 < d.mean() < 0.6, (name, d.mean())


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared data not present")
def test_bundle_matches_shared_sources():
    bg = np.load(SHARED / "movingai_bg512" / "bg512.npz")
    assert np.array_equal(np.stack(load_source("bg512")["maps"]), bg["maps"])
    st = np.load(SHARED / "movingai_street" / "street.npz")
    src = load_source("street")
    for res in (256, 512):
        keep = [str(n).split("_")[1] == "2" for n in st[f"names_{res}"]]
        assert np.array_equal(np.stack(src[f"maps_{res}"]), st[f"maps_{res}"][keep])
    mp = np.load(SHARED / "mp_tmp" / "mp_032_neural_astar.npz")
    assert np.array_equal(np.stack(load_source("mp32_test")["maps"]), mp["test_maps"])
