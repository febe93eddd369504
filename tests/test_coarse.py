"""The coarse planes of the cf net (upathfinder.nn.coarse) against scipy's Dijkstra and a BFS on the pooled grid.

The pooled grid's moves are the ``squeeze`` rule's (every diagonal between free cells, no corner rule), so the
reference is ``tests/reference.scipy_dijkstra(..., "squeeze")``, a graph built cell by cell for scipy."""


import numpy as np
import pytest
import torch

from reference import bfs_moves, scipy_dijkstra
from upathfinder.errors import InputError
from upathfinder.nn.coarse import UNKNOWN, coarse_distance, coarse_planes
from upathfinder.nn.model import ModelConfig, octile_plane, plane_count, with_planes
from upathfinder.nn.nets import build_model

STEPS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]




def _tasks(n, side, density, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        blocked = rng.random((side, side)) < density
        free = np.argwhere(~blocked)
        goal = tuple(free[rng.integers(len(free))])
        yield blocked, goal


@pytest.mark.parametrize("density", [0.2, 0.4])
def test_distance_is_scipys_dijkstra_on_the_pooled_grid(density):
    for blocked, goal in _tasks(8, 12, density, seed=int(density * 10)):
        ref = scipy_dijkstra(blocked, goal, "squeeze")
        g = torch.zeros(1, 12, 12)
        g[0, goal[0], goal[1]] = 1
        d = coarse_distance(torch.from_numpy(blocked).float()[None], g, iters=144)[0].double().numpy()
        reach = np.isfinite(ref)
        assert np.array_equal(reach, d < UNKNOWN / 2)
        assert np.abs(d[reach] - ref[reach]).max() < 1e-4


def test_fewer_rounds_know_exactly_the_blocks_within_that_many_moves():
    """Round k knows a block iff a path of at most k moves exists (BFS), and never reports less than h*."""
    for blocked, goal in _tasks(6, 14, 0.35, seed=3):
        ref = scipy_dijkstra(blocked, goal, "squeeze")
        hops = bfs_moves(blocked, goal, STEPS)
        g = torch.zeros(1, 14, 14)
        g[0, goal[0], goal[1]] = 1
        for k in (1, 3, 6):
            d = coarse_distance(torch.from_numpy(blocked).float()[None], g, iters=k)[0].double().numpy()
            known = d < UNKNOWN / 2
            assert np.array_equal(known, hops <= k)
            assert (d[known] >= ref[known] - 1e-4).all()


def _input(blocked: np.ndarray, goal):
    x = torch.zeros(1, 2, *blocked.shape)
    x[0, 0] = torch.from_numpy(blocked).float()
    x[0, 1, goal[0], goal[1]] = 1
    return x


@pytest.mark.parametrize("f", [2, 4])
def test_planes_follow_the_stated_rule(f):
    """Both pooling rules (open: blocked when more than half is obstacle; closed: at least half; the goal's block
    free), upsampling, the slack and the fallbacks, recomputed cell by cell from scipy's distances."""
    side, k = 16, 16 // f
    for blocked, goal in _tasks(5, side, 0.3, seed=5 + f):
        x = _input(blocked, goal)
        hoct = octile_plane(x[:, 1])[:, 0] * side
        p = coarse_planes(x, hoct, f, iters=64)[0].double().numpy()
        share = blocked.reshape(k, f, k, f).mean(axis=(1, 3))
        cg = (goal[0] // f, goal[1] // f)
        for plane, pooled in ((0, share > 0.5), (2, share >= 0.5)):
            pooled[cg] = False
            ref = scipy_dijkstra(pooled, cg, "squeeze")
            for r in range(side):
                for c in range(side):
                    d = ref[r // f, c // f]
                    ho = float(hoct[0, r, c])
                    want = ho / max(ho, f * d - f * 2 ** 0.5) if np.isfinite(d) and ho > 0 else 1.0
                    assert p[plane + 1, r, c] == float(np.isfinite(d))
                    assert abs(p[plane, r, c] - want) < 1e-5, (plane, r, c)
        assert p[[0, 2]].min() > 0 and p[[0, 2]].max() <= 1


def test_the_closed_rule_keeps_a_wall_the_open_rule_loses():
    blocked = np.zeros((32, 32), bool)
    blocked[:28, 15:17] = True  # two cells thick, across two blocks: half of each block is wall
    x = _input(blocked, (2, 28))
    p = coarse_planes(x, octile_plane(x[:, 1])[:, 0] * 32, 2, 64)[0]
    assert float(p[0, 2, 4]) == 1.0    # open rule: the wall vanished, straight line
    assert float(p[2, 2, 4]) < 0.5     # closed rule: behind the wall, the detour doubles the distance
    assert float(p[2, 2, 24]) == 1.0   # on the goal's side: straight line
    blocked[:, 15:17] = True            # the gap closed: the closed rule knows no path, the open rule still does
    p = coarse_planes(_input(blocked, (2, 28)), octile_plane(x[:, 1])[:, 0] * 32, 2, 64)[0]
    assert float(p[3, 2, 4]) == 0.0 and float(p[1, 2, 4]) == 1.0


@pytest.mark.parametrize("arch", ["transpath", "compact"])
def test_nets_read_the_planes(arch):
    cfg = ModelConfig(arch=arch, skips=arch == "compact", coarse_factor=2, coarse_mode="input")
    assert plane_count(cfg) == 6
    torch.manual_seed(0)
    net = build_model(cfg).eval()
    assert net(torch.zeros(1, 2, 64, 64)).shape == (1, 1, 64, 64)
    x = _input(np.zeros((64, 64), bool), (5, 60))
    planes = with_planes(cfg, x)
    assert planes.shape == (1, 6, 64, 64)
    assert torch.equal(planes[:, :2], x)
    assert float(planes[0, 2, 5, 2]) == 1.0 and float(planes[0, 4, 5, 2]) == 1.0
    y = x.clone()
    y[0, 0, :60, 30:32] = 1   # a wall between start and goal, open at the bottom: both rules see it
    assert float(with_planes(cfg, y)[0, 2, 5, 2]) < 0.6 and float(with_planes(cfg, y)[0, 4, 5, 2]) < 0.6


@pytest.mark.parametrize("bad", [3, -2, 16])
def test_bad_factor_is_refused(bad):
    with pytest.raises(InputError, match="coarse_factor"):
        ModelConfig(coarse_factor=bad)
    with pytest.raises(InputError, match="coarse_mode"):
        ModelConfig(coarse_factor=2, coarse_mode="sum")


@pytest.mark.parametrize("mode,rule", [("input", "open"), ("product", "linked")])
def test_onnx_graph_computes_the_planes(tmp_path, mode, rule):
    # The relaxation (and the linked rule's move costs) are traced into the graph: ONNX must match torch at the
    # training size and at one the graph pads.
    pytest.importorskip("onnxruntime")
    from upathfinder.nn.export import check_onnx, export_onnx

    torch.manual_seed(0)
    cfg = ModelConfig(arch="compact", skips=True, coarse_factor=2, coarse_mode=mode, coarse_rule=rule,
                      coarse_iters=16)
    net = build_model(cfg).eval()
    out = export_onnx(net, tmp_path / "c.onnx", weights_name="coarse-test")
    for size in (64, 40):
        assert check_onnx(out, net, size=size, n=2) < 1e-5


def test_weights_keep_the_planes_and_old_sidecars_load_without_them(tmp_path):
    import json

    from upathfinder.nn.train_config import TrainConfig
    from upathfinder.nn.weights import load_model, read_meta, save_model

    cfg = TrainConfig(out=str(tmp_path), arch="compact", skips=True, coarse_factor=4, coarse_mode="input",
                      coarse_iters=8).model_config()
    assert (cfg.coarse_factor, cfg.coarse_mode, cfg.coarse_iters) == (4, "input", 8)
    torch.manual_seed(0)
    net = build_model(cfg).eval()
    p = save_model(net, tmp_path / "c", {"name": "coarse-test"})
    assert read_meta(p)["architecture"]["coarse_factor"] == 4
    back = load_model(p)
    x = torch.from_numpy(np.random.default_rng(0).random((2, 2, 64, 64)) < 0.3).float()
    x[:, 1] = 0
    x[:, 1, 3, 4] = 1
    x[:, 0, 3, 4] = 0
    with torch.no_grad():
        assert back.config == net.config and torch.equal(back(x), net(x))
    # A sidecar written before the field existed is a net without the planes.
    plain = build_model(ModelConfig(arch="compact", skips=True))
    q = save_model(plain, tmp_path / "old")
    js = q.with_suffix(".json")
    old = json.loads(js.read_text())
    for k in ("coarse_factor", "coarse_mode", "coarse_iters", "coarse_rule"):
        del old["architecture"][k]
    js.write_text(json.dumps(old))
    assert load_model(q).config.coarse_factor == 0


@pytest.mark.parametrize("arch", ["transpath", "compact"])
def test_product_is_the_plain_nets_cf_times_the_open_rule(arch):
    """Mode 'product' takes a trained net's tensors unchanged and multiplies its cf by the open-rule coarse cf."""
    plain_cfg = ModelConfig(arch=arch, skips=arch == "compact")
    torch.manual_seed(0)
    plain = build_model(plain_cfg).eval()
    cfg = ModelConfig(**{**plain_cfg.to_dict(), "coarse_factor": 2, "coarse_mode": "product", "coarse_iters": 64})
    prod = build_model(cfg).eval()
    prod.load_state_dict(plain.state_dict(), strict=True)
    assert plane_count(cfg) == 2
    blocked = np.zeros((64, 64), bool)
    blocked[:56, 30:34] = True
    x = _input(blocked, (4, 60))
    with torch.no_grad():
        got, base = prod(x), plain(x)
    open_cf = coarse_planes(x, octile_plane(x[:, 1])[:, 0] * 64, 2, 64)[:, :1]
    assert torch.allclose(got, base * open_cf, atol=1e-6)
    assert float(open_cf[0, 0, 4, 2]) < 0.7 and float(got[0, 0, 4, 2]) < float(base[0, 0, 4, 2])


def test_the_export_rounds_equal_the_eager_rounds_bit_for_bit(monkeypatch):
    """The exported graph uses one unfold a round, eager torch shifted views: the same minima of the same sums."""
    rng = np.random.default_rng(11)
    blocked = torch.from_numpy(rng.random((3, 20, 20)) < 0.35).float()
    goal = torch.zeros(3, 20, 20)
    goal[:, 4, 15] = 1
    eager = coarse_distance(blocked, goal, iters=30)
    monkeypatch.setattr(torch.compiler, "is_exporting", lambda: True)
    assert torch.equal(coarse_distance(blocked, goal, iters=30), eager)
    assert (eager < UNKNOWN / 2).sum() > 100


def _block_graph_distance(blocked, goal, f, hops):
    """The linked rule rebuilt from its definition, for scipy: blocks are nodes; B and its neighbour B + D are
    joined (cost 1 or sqrt 2) when a path of at most ``hops`` fine moves between free cells (squeeze rule)
    leads from a cell of B to a cell of B + D."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    side = blocked.shape[0]
    k = side // f
    free = ~blocked
    free[goal] = True

    def nbrs(cell):
        r, c = cell
        return [(r + dr, c + dc) for dr, dc in STEPS
                if 0 <= r + dr < side and 0 <= c + dc < side and free[r + dr, c + dc]]

    edges = set()
    for r in range(side):
        for c in range(side):
            if not free[r, c]:
                continue
            reach = set(nbrs((r, c)))
            if hops == 2:
                reach |= {b for a in list(reach) for b in nbrs(a)}
            for rr, cc in reach:
                a, b = (r // f, c // f), (rr // f, cc // f)
                if a != b and max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1:
                    edges.add((a, b))
    rows = [a[0] * k + a[1] for a, _ in edges]
    cols = [b[0] * k + b[1] for _, b in edges]
    vals = [1.0 if a[0] == b[0] or a[1] == b[1] else 2 ** 0.5 for a, b in edges]
    m = coo_matrix((vals, (rows, cols)), shape=(k * k, k * k)).tocsr()
    return dijkstra(m, directed=True, indices=(goal[0] // f) * k + goal[1] // f).reshape(k, k)


@pytest.mark.parametrize("f,hops", [(2, 1), (2, 2), (4, 2)])
def test_linked_distance_is_scipys_dijkstra_on_the_block_graph(f, hops):
    from upathfinder.nn.coarse import linked_moves

    side, known = 16, 0
    for blocked, goal in _tasks(6, side, 0.45, seed=20 + f + hops):
        ref = _block_graph_distance(blocked, goal, f, hops)
        x = _input(blocked, goal)
        cg = torch.nn.functional.max_pool2d(x[:, 1:2], f)[:, 0]
        d = coarse_distance(None, cg, iters=64, links=linked_moves(x[:, 0], x[:, 1], f, hops))[0].double().numpy()
        reach = np.isfinite(ref)
        assert np.array_equal(reach, d < UNKNOWN / 2)
        assert np.abs(d[reach] - ref[reach]).max() < 1e-4
        known += int(reach.sum()) - 1
    assert known > 12  # not a test of isolated goals


def test_two_hops_only_add_moves():
    from upathfinder.nn.coarse import linked_moves

    rng = np.random.default_rng(4)
    obst = torch.from_numpy(rng.random((4, 24, 24)) < 0.4).float()
    goal = torch.zeros(4, 24, 24)
    goal[:, 5, 5] = 1
    obst[:, 5, 5] = 0
    one, two = linked_moves(obst, goal, 2, 1), linked_moves(obst, goal, 2, 2)
    assert (two <= one).all() and (two < one).any()


def test_linked_keeps_a_one_cell_wall_the_open_rule_loses():
    """A wall one cell thick, at an odd and at an even column: pooled by 2 the open rule drops it (no block is
    more than half obstacle), the linked rule keeps it, so the far side sees the detour through the gap."""
    for col in (7, 8):
        blocked = np.zeros((16, 16), bool)
        blocked[:14, col] = True  # open at the bottom two rows
        x = _input(blocked, (0, 15))
        hoct = octile_plane(x[:, 1])[:, 0] * 16
        p = coarse_planes(x, hoct, 2, iters=64, rules=("open", "linked"))[0]
        assert float(p[0, 0, 0]) == 1.0  # open: the octile estimate stands
        hstar = scipy_dijkstra(blocked, (0, 15), "squeeze")[0, 0]
        linked_h = 15.0 / float(p[2, 0, 0])  # h_oct / cf
        assert float(p[2, 0, 0]) < 0.6 and linked_h <= hstar + 1e-6


def test_linked_rule_is_for_the_product_mode_only():
    assert ModelConfig(coarse_factor=2, coarse_rule="linked").coarse_rule == "linked"
    with pytest.raises(InputError, match="coarse_rule"):
        ModelConfig(coarse_factor=2, coarse_mode="prior", coarse_rule="linked")
    with pytest.raises(InputError, match="coarse_rule"):
        ModelConfig(coarse_factor=2, coarse_rule="closed")
