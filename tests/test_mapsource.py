"""Training data from map files (.map, folders, suite .npz) and the dihedral augmentation."""

from __future__ import annotations

import hashlib
import itertools
import pickle

import numpy as np
import pytest

from upathfinder.core.dijkstra import correction_factor
from upathfinder.dataset import LabelledDataset, item_rng
from upathfinder.errors import FormatError, InputError
from upathfinder.io.movingai import write_map
from upathfinder.io.suite import Suite, save_suite
from upathfinder.maps.dihedral import dihedral, dihedral_cell
from upathfinder.maps.registry import generate
from upathfinder.maps.resample import half_pool
from upathfinder.mapsource import crop, draw_map, load_sources, parse_rescale, parse_spec

DIAGONALS = ("squeeze", "cut", "nocut")  # training labels use squeeze; the other two are symmetric as well


def _rooms(h: int, w: int, seed: int) -> np.ndarray:
    """A map with walls and doors (so crops differ by position), deterministic in ``seed``."""
    rng = np.random.default_rng(seed)
    g = rng.random((h, w)) < 0.15
    g[:, w // 3] = True
    g[h // 2, :] = True
    g[rng.integers(h), w // 3] = False
    g[h // 2, rng.integers(w)] = False
    return g


@pytest.fixture
def levels(tmp_path):
    """A folder with .map files at two depths, and the maps in the documented (sorted relative path) order."""
    root = tmp_path / "levels"
    (root / "sub").mkdir(parents=True)
    maps = {"b.map": _rooms(40, 50, 1), "a.map": _rooms(24, 30, 2), "sub/c.map": _rooms(10, 12, 3)}
    for name, g in maps.items():
        write_map(root / name, g)
    (root / "notes.txt").write_text("not a map")
    return root, [maps[k] for k in ("a.map", "b.map", "sub/c.map")]


# ------------------------------------------------------------------------------------------------ dihedral

def test_dihedral_cells_follow_the_arrays_and_the_eight_transforms_differ():
    shape = (3, 5)
    a = np.arange(15).reshape(shape)
    seen = set()
    for k in range(8):
        t = dihedral(a, k)
        for r, c in itertools.product(range(3), range(5)):
            assert t[dihedral_cell((r, c), shape, k)] == a[r, c]
        seen.add(t.tobytes() + bytes(t.shape))
    assert len(seen) == 8
    assert np.array_equal(dihedral(a, 0), a)
    with pytest.raises(InputError, match="0..7"):
        dihedral(a, 8)


@pytest.mark.parametrize("diagonal", DIAGONALS)
def test_cf_is_invariant_under_the_eight_transforms(diagonal):
    # The exact cf of a transformed map and goal equals the transformed cf of the original, bit for bit.
    for seed, name in enumerate(("beta-figures", "uniform", "figures")):
        g = generate(name, 32, seed)
        free = np.argwhere(~g)
        goal = tuple(int(v) for v in free[(17 * seed + 5) % len(free)])
        cf, mask = correction_factor(g, goal, diagonal)
        assert (cf[mask] < 1).any()  # a map where cf is not trivially 1, so the comparison means something
        for k in range(8):
            cf_k, mask_k = correction_factor(dihedral(g, k), dihedral_cell(goal, g.shape, k), diagonal)
            assert np.array_equal(cf_k, dihedral(cf, k)), (name, k)
            assert np.array_equal(mask_k, dihedral(mask, k))


def test_augmented_items_are_deterministic_transforms_of_the_plain_items():
    plain = LabelledDataset("beta-figures", 16, n=24, seed=3)
    aug = LabelledDataset("beta-figures", 16, n=24, seed=3, augment="dihedral")
    again = LabelledDataset("beta-figures", 16, n=24, seed=3, augment="dihedral")
    xa, ya, ma, ga, qa = aug.get_batch(range(24), with_tasks=True)
    xb, yb, mb = again.get_batch(list(range(24))[::-1])
    assert np.array_equal(xa, xb[::-1]) and np.array_equal(ya, yb[::-1]) and np.array_equal(ma, mb[::-1])
    x1, y1, m1 = aug[7]
    assert np.array_equal(x1, xa[7]) and np.array_equal(y1, ya[7])
    xp, yp, mp, gp, qp = plain.get_batch(range(24), with_tasks=True)
    used = []
    for i in range(24):
        # The transform is drawn after the goal, from the item's own stream: it is the next draw there.
        rng = item_rng(3, i)
        plain._draw(rng, i, 1)
        k = int(rng.integers(8))
        used.append(k)
        assert np.array_equal(ga[i], dihedral(gp[i], k))
        assert tuple(qa[i]) == dihedral_cell(tuple(qp[i]), (16, 16), k)
        assert np.array_equal(ya[i], dihedral(yp[i], k)) and np.array_equal(ma[i], dihedral(mp[i], k))
    assert len(set(used)) >= 4
    with pytest.raises(InputError, match="augment='flip'"):
        LabelledDataset("uniform", 16, n=1, seed=0, augment="flip")


# ------------------------------------------------------------------------------------------- map sources

def test_folder_is_read_recursively_in_sorted_order_with_hashes(levels):
    root, maps = levels
    src = load_sources(str(root))
    (only,) = src.sources
    assert len(only.maps) == 3 and all(np.array_equal(a, b) for a, b in zip(only.maps, maps, strict=True))
    assert list(src.files) == [str(root / "a.map"), str(root / "b.map"), str(root / "sub" / "c.map")]
    for path, digest in src.files.items():
        assert digest == hashlib.sha256(open(path, "rb").read()).hexdigest()
    mix = load_sources(f"beta-figures,{root},{root / 'a.map'}")
    assert mix.names == ("beta-figures", str(root), str(root / "a.map")) and len(mix.files) == 3


def test_crop_is_a_window_or_an_obstacle_padded_map():
    big = _rooms(40, 50, 7)
    for seed in range(5):
        w = crop(big, 16, np.random.default_rng(seed))
        assert w.shape == (16, 16)
        assert any(np.array_equal(w, big[r:r + 16, c:c + 16]) for r in range(25) for c in range(35))
    small = np.zeros((5, 30), bool)  # shorter than the window in rows, longer in columns
    offsets = set()
    for seed in range(20):
        w = crop(small, 16, np.random.default_rng(seed))
        rows = np.flatnonzero((~w).any(axis=1))
        assert w.shape == (16, 16) and int((~w).sum()) == 5 * 16 and np.array_equal(rows, rows[0] + np.arange(5))
        offsets.add(int(rows[0]))
    assert len(offsets) > 3 and offsets <= set(range(12))


def test_map_file_items_follow_the_documented_rule(levels):
    root, maps = levels
    ds = LabelledDataset(str(root), 16, n=12, seed=5, rescale="1,2")
    x, y, m, grids, goals = ds.get_batch(range(12), with_tasks=True)
    checked = 0
    for i in range(12):
        rng = item_rng(5, i)
        f = (1, 2)[int(rng.integers(2))]
        window = crop(maps[int(rng.integers(3))], 16 * f, rng)
        want = half_pool(window, (16, 16)) if f == 2 else window
        free = np.flatnonzero(~want.ravel())
        if free.size < 2:
            continue  # redrawn: covered by the purity checks below
        k = int(free[rng.integers(free.size)])
        assert np.array_equal(grids[i], want) and tuple(goals[i]) == (k // 16, k % 16)
        cf, mask = correction_factor(grids[i], tuple(goals[i]))
        assert np.array_equal(y[i], cf.astype(np.float32)) and np.array_equal(m[i] > 0, mask)
        checked += 1
    assert checked >= 10 and grids.shape == (12, 16, 16)


def test_map_file_items_are_pure_functions_of_contents_and_index(levels, tmp_path):
    root, maps = levels
    a = LabelledDataset(str(root), 16, n=10, seed=2, augment="dihedral")
    copy = tmp_path / "elsewhere"
    copy.mkdir()
    for j, g in enumerate(maps):  # same contents, other names in the same sorted order
        write_map(copy / f"{j}.map", g)
    b = LabelledDataset(str(copy), 16, n=10, seed=2, augment="dihedral")
    xa, ya, _ = a.get_batch(range(10))
    xb, yb, _ = b.get_batch([9 - i for i in range(10)])
    assert np.array_equal(xa, xb[::-1]) and np.array_equal(ya, yb[::-1])
    c = LabelledDataset(str(root), 16, n=10, seed=3)
    assert not np.array_equal(c.get_batch(range(10))[0], xa)
    # DataLoader workers get a pickled copy (the maps travel with it; nothing is re-read from disk).
    for path in root.rglob("*.map"):
        path.unlink()
    w = pickle.loads(pickle.dumps(a))
    assert np.array_equal(w.get_batch(range(10))[0], xa)


def test_suite_npz_source_uses_its_distinct_maps(tmp_path):
    g1, g2 = _rooms(20, 20, 4), _rooms(20, 20, 5)
    maps = np.stack([g1, g2, g1])
    starts = np.array([tuple(np.argwhere(~g)[0]) for g in maps])
    goals = np.array([tuple(np.argwhere(~g)[-1]) for g in maps])
    p = save_suite(Suite(maps, starts, goals, np.array(["x"] * 3), np.ones(3) * 10), tmp_path / "s.npz")
    (src,) = load_sources(str(p)).sources
    assert len(src.maps) == 2 and np.array_equal(src.maps[0], g1) and np.array_equal(src.maps[1], g2)
    g = draw_map(src, 16, (1,), np.random.default_rng(0))
    assert g.shape == (16, 16)


def test_bad_inputs_are_one_line_errors_naming_the_file(tmp_path):
    bad = tmp_path / "bad.map"
    bad.write_text("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n")
    with pytest.raises(FormatError, match=r"bad\.map:6: unknown map character 'x'"):
        load_sources(str(bad))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FormatError, match="empty: no .map files"):
        load_sources(str(empty))
    walls = tmp_path / "walls.map"
    write_map(walls, np.ones((4, 4), bool))
    with pytest.raises(FormatError, match="walls.map: no free cell"):
        load_sources(f"uniform,{walls}")
    for spec, msg in (("nope", "unknown map generator 'nope'"), (str(tmp_path / "gone.map"), "no such file"),
                      (str(tmp_path / "gone"), "no such file"), (",", "item 1 is empty")):
        with pytest.raises(InputError, match=msg):
            parse_spec(spec)
    (tmp_path / "x.png").write_bytes(b"")
    with pytest.raises(InputError, match="x.png: not a .map file"):
        parse_spec(str(tmp_path / "x.png"))
    for text in ("0", "1,a", "-2"):
        with pytest.raises(InputError, match="rescale factor"):
            parse_rescale(text)
