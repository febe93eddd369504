"""Evaluation harness: metrics, baseline handling, workers, JSON shape, CLI errors, learned planner, report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import upathfinder
from upathfinder.cli.main import main
from upathfinder.eval.evaluate import Evaluator, evaluate, prepare_planners
from upathfinder.eval.report import crossover, frontier_gap, planner_label, run_report
from upathfinder.io.suite import Suite, save_suite
from upathfinder.planners import HeuristicPlanner, get_planner
from upathfinder.scoring import METRIC_KEYS, aggregate, keep_mask, task_ratios

SQ2 = math.sqrt(2.0)


def _suite(grids, starts, goals, topo) -> Suite:
    """A hand-made suite whose stored costs come from the core A*."""
    g = np.asarray(grids, dtype=bool)
    st, go = np.asarray(starts, np.int64), np.asarray(goals, np.int64)
    cost = upathfinder.astar_batch(g, st, go).cost
    return Suite(g, st, go, np.asarray(topo), cost)


@pytest.fixture(scope="module")
def wall_suite() -> Suite:
    """Four 8x8 tasks around walls (two topologies) plus one too easy for octile and one start == goal."""
    g = np.zeros((6, 8, 8), bool)
    g[0, :7, 4] = True                  # wall with a gap at the bottom
    g[1, 1:, 3] = True                  # wall with a gap at the top
    g[2, 2:6, 2:6] = True               # a block in the middle
    g[3, :7, 2] = True
    g[3, 1:, 5] = True                  # a zig-zag
    starts = [[0, 0], [7, 0], [0, 0], [0, 0], [0, 0], [3, 3]]
    goals = [[0, 7], [7, 7], [7, 7], [7, 7], [7, 7], [3, 3]]
    return _suite(g, starts, goals, ["wall", "wall", "block", "block", "empty", "empty"])


@pytest.fixture(scope="module")
def upf_small() -> Suite:
    from upathfinder.suites import build_suite

    return build_suite("perlin,prim_maze,tmp,masked_pyramid", size=64, per_topology=3, show_progress=False)


# ------------------------------------------------------------------------------------------------ metrics


def test_task_ratios_and_aggregate_by_hand():
    cost = np.array([10.0, 12.0, np.inf, 10.0 * (1 + 5e-7)])
    exp = np.array([50, 20, 99, 100])
    found = np.array([True, True, False, True])
    base_cost = np.full(4, 10.0)
    base_exp = np.array([100, 100, 100, 50])
    cr, er, opt = task_ratios(cost, exp, found, base_cost, base_exp)
    assert cr[:2].tolist() == [1.0, 1.2] and np.isnan(cr[2])
    assert er[[0, 1, 3]].tolist() == [0.5, 0.2, 2.0] and np.isnan(er[2])
    assert opt.tolist() == [True, False, False, True]  # 5e-7 relative is within 1e-6
    a = aggregate(cr, er, opt, found)
    assert a["n"] == 4 and a["failures"] == 1
    assert a["optimal_found"] == 0.5
    ratios = np.array([1.0, 1.2, 1 + 5e-7])
    assert a["cost_ratio_mean"] == pytest.approx(ratios.mean(), abs=1e-15)
    assert a["cost_ratio_std"] == pytest.approx(math.sqrt(((ratios - ratios.mean()) ** 2).mean()), abs=1e-15)
    assert a["exp_ratio_mean"] == pytest.approx((0.5 + 0.2 + 2.0) / 3)
    assert set(a) == set(METRIC_KEYS)


def test_zero_expansion_baseline_and_all_failed():
    cr, er, opt = task_ratios(np.array([0.0]), np.array([0]), np.array([True]), np.array([0.0]), np.array([0]))
    assert cr.tolist() == [1.0] and er.tolist() == [0.0] and opt.tolist() == [True]
    a = aggregate(np.array([np.nan]), np.array([np.nan]), np.array([False]), np.array([False]))
    assert a == {"n": 1, "optimal_found": 0.0, "cost_ratio_mean": None, "cost_ratio_std": None,
                 "cost_ratio_max": None, "exp_ratio_mean": None, "exp_ratio_std": None, "failures": 1}


def test_keep_mask_rule():
    starts = np.array([[0, 0], [0, 0], [2, 2], [0, 0]])
    goals = np.array([[0, 4], [0, 4], [2, 2], [3, 3]])
    # h_oct: 4, 4, 0, 3*sqrt2; 4.2 = 1.05 * 4 exactly counts as kept, a float hair below as well
    cost = np.array([4.0, 4.2 * (1 - 1e-12), 0.0, 3 * SQ2 * 1.04])
    assert keep_mask(starts, goals, cost, np.ones(4, bool)).tolist() == [False, True, False, False]
    assert not keep_mask(starts[1:2], goals[1:2], cost[1:2], np.array([False]))[0]


def test_evaluate_matches_independent_computation(wall_suite):
    s = wall_suite
    r = evaluate(s, ["wastar:2", "oracle"], workers=1, progress=False)
    assert r.kept.tolist() == [True, True, True, True, False, False]  # empty-grid task too easy; start == goal
    j = r.to_json()
    assert j["suite"] == {"path": "<memory>", "n": 6, "kept": 4, "diagonal": "squeeze", "connectivity": 8}
    assert list(j["planners"]) == ["wastar:2", "oracle"]  # the baseline ran but was not requested
    base = [upathfinder.astar(s.maps[i], s.starts[i], s.goals[i]) for i in range(4)]
    wa = [upathfinder.astar(s.maps[i], s.starts[i], s.goals[i], weight=2.0) for i in range(4)]
    cost_r = np.array([w.cost / b.cost for w, b in zip(wa, base, strict=True)])
    exp_r = np.array([w.expansions / b.expansions for w, b in zip(wa, base, strict=True)])
    opt = np.array([abs(w.cost - b.cost) <= 1e-6 * b.cost for w, b in zip(wa, base, strict=True)])
    a = j["planners"]["wastar:2"]["all"]
    assert a["n"] == 4 and a["failures"] == 0
    assert a["optimal_found"] == opt.mean()
    assert a["cost_ratio_mean"] == pytest.approx(cost_r.mean(), rel=1e-12)
    assert a["exp_ratio_mean"] == pytest.approx(exp_r.mean(), rel=1e-12)
    assert a["exp_ratio_std"] == pytest.approx(exp_r.std(), rel=1e-9, abs=1e-12)
    wall = j["planners"]["wastar:2"]["per_topology"]["wall"]
    assert wall["n"] == 2 and wall["exp_ratio_mean"] == pytest.approx(exp_r[:2].mean(), rel=1e-12)
    assert set(j["planners"]["oracle"]["per_topology"]) == {"wall", "block"}  # no kept task in "empty"
    assert a["runtime_s"] == pytest.approx(a["predict_s"] + a["search_s"])


def test_astar_against_itself_is_exactly_one(upf_small):
    r = evaluate(upf_small, ["astar"], workers=1, progress=False)
    a = r.summary("astar")["all"]
    assert (a["optimal_found"], a["cost_ratio_mean"], a["exp_ratio_mean"]) == (1.0, 1.0, 1.0)
    assert (a["cost_ratio_std"], a["exp_ratio_std"], a["failures"]) == (0.0, 0.0, 0)
    assert a["n"] == len(upf_small) == r.to_json()["suite"]["kept"]  # every UPF task passes the rule


def test_failures_are_counted_and_left_out_of_means(wall_suite):
    blocked_goal = tuple(wall_suite.goals[0])

    def fn(grids, goals, diagonal):
        h = np.zeros(grids.shape)  # h = 0: Dijkstra order, optimal
        h[[tuple(q) == blocked_goal for q in goals]] = np.inf  # inf at the start prunes it: no path
        return h

    r = evaluate(wall_suite.subset([0, 1]), [HeuristicPlanner("prune", fn=fn)], workers=1, progress=False)
    cr, er, opt, found = r.ratios("prune")
    assert found.tolist() == [False, True] and opt.tolist() == [False, True]
    a = r.summary("prune")["all"]
    assert (a["n"], a["failures"], a["optimal_found"]) == (2, 1, 0.5)
    assert a["cost_ratio_mean"] == 1.0 and a["cost_ratio_std"] == 0.0
    assert a["exp_ratio_mean"] == er[1] and np.isnan(er[0])


def test_oracle_optimal_and_never_more_expansions(upf_small):
    r = evaluate(upf_small, ["oracle"], workers=1, progress=False)
    cr, er, opt, found = r.ratios("oracle")
    assert opt.all() and found.all()
    assert (er <= 1.0).all()
    assert r.summary("oracle")["all"]["optimal_found"] == 1.0


def test_workers_do_not_change_results(upf_small):
    names = ["astar", "wastar:2", "oracle"]
    one = evaluate(upf_small, names, workers=1, progress=False)
    two = evaluate(upf_small, names, workers=2, progress=False)
    for name in names:
        a, b = one.runs[name], two.runs[name]
        for key in ("cost", "expansions", "generated", "found"):
            assert np.array_equal(getattr(a, key), getattr(b, key)), (name, key)
        assert one.summary(name)["per_topology"] == two.summary(name)["per_topology"]
    bare = upathfinder.astar_batch(upf_small.maps, upf_small.starts, upf_small.goals, weight=2.0)
    assert np.array_equal(two.runs["wastar:2"].expansions, bare.expansions)
    idx = np.array([5, 0, 7, 2])  # not contiguous, not sorted
    with Evaluator(upf_small, workers=2, show_progress=False) as ev:
        sub = ev.run(get_planner("oracle"), idx)
    assert np.array_equal(sub.expansions, one.runs["oracle"].expansions[idx])


def test_json_schema_exact_keys(wall_suite, tmp_path):
    out = tmp_path / "r.json"
    evaluate(wall_suite, ["astar", "wastar:2"], workers=1, progress=False).write_json(out)
    j = json.loads(out.read_text())
    assert {"suite", "planners"} <= set(j)
    assert set(j["suite"]) == {"path", "n", "kept", "diagonal", "connectivity"}
    assert (j["suite"]["diagonal"], j["suite"]["connectivity"]) == ("squeeze", 8)
    assert list(j["planners"]) == ["astar", "wastar:2"]
    for entry in j["planners"].values():
        assert set(entry) == {"all", "per_topology"}
        assert set(entry["all"]) == {"n", "optimal_found", "cost_ratio_mean", "cost_ratio_std", "cost_ratio_max",
                                     "exp_ratio_mean", "exp_ratio_std", "failures", "runtime_s", "predict_s",
                                     "search_s"}
        for t in entry["per_topology"].values():
            assert set(t) == {"n", "optimal_found", "cost_ratio_mean", "cost_ratio_std", "cost_ratio_max",
                              "exp_ratio_mean", "exp_ratio_std", "failures"}
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write leaves no temp file


# ------------------------------------------------------------------------------------------------ CLI


def _cli_error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("upathfinder: error: "), err
    return err[0]


def test_cli_errors(capsys, tmp_path, wall_suite):
    good = save_suite(wall_suite, tmp_path / "s.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip")
    nokey = tmp_path / "nokey.npz"
    np.savez(nokey, maps=wall_suite.maps)
    base = ["eval", "--workers", "1", "--no-progress"]
    assert "no such file" in _cli_error(capsys, [*base, "--suite", str(tmp_path / "none.npz")])
    assert "garbage.npz" in _cli_error(capsys, [*base, "--suite", str(garbage), "--planner", "astar"])
    assert "'starts'" in _cli_error(capsys, [*base, "--suite", str(nokey), "--planner", "astar"])
    assert "unknown planner 'dfs'" in _cli_error(capsys, [*base, "--suite", str(good), "--planner", "dfs"])
    assert "not found" in _cli_error(capsys, [*base, "--suite", str(good), "--planner", "upath:no-such-model"])
    assert "--batch-size" in _cli_error(capsys, [*base, "--suite", str(good), "--planner", "wastar:2",
                                                 "--batch-size", "0"])
    assert "workers" in _cli_error(capsys, ["eval", "--suite", str(good), "--workers", "0"])
    assert "batch" in _cli_error(capsys, ["report", "--suite", str(good), "--out", str(tmp_path / "r"),
                                          "--batch-sizes", "1,0"])


def test_cli_eval_writes_json_and_markdown(capsys, tmp_path, wall_suite):
    good = save_suite(wall_suite, tmp_path / "s.npz")
    js, md = tmp_path / "o.json", tmp_path / "o.md"
    assert main(["eval", "--suite", str(good), "--planner", "wastar:2", "--planner", "astar", "--workers", "1",
                 "--no-progress", "--json", str(js), "--markdown", str(md)]) == 0
    out = capsys.readouterr().out
    assert "wastar:2" in out and "optimal found" in out
    j = json.loads(js.read_text())
    assert list(j["planners"]) == ["wastar:2", "astar"] and j["suite"]["path"] == str(good)
    assert "| wastar:2 |" in md.read_text()


# ------------------------------------------------------------------------------------------------ learned


@pytest.fixture
def one_torch_thread():
    # On a small shared box (2 cores, other jobs running) torch's 2 OpenMP threads spin against the other
    # processes: a 64x64 forward pass takes ~2 s instead of ~0.08 s. One thread keeps these tests short.
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_transpath_whole_path(upf_small, one_torch_thread):
    s = upf_small.select(per_topology=1)
    r = evaluate(s, ["transpath", "astar"], workers=1, batch_size=2, progress=False)
    run = r.runs["transpath"]
    assert run.learned and run.predict_s > 0 and run.search_s > 0
    a = r.summary("transpath")["all"]
    assert a["n"] == len(s) and a["failures"] == 0  # a finite learned heuristic always finds a path
    assert a["cost_ratio_mean"] >= 1.0 - 1e-12
    # the harness's heuristic is exactly the planner's: same result as the planner's own solve_batch
    p = get_planner("transpath")
    direct = p.solve_batch(s.maps, s.starts, s.goals, s.diagonal, batch_size=2)
    assert np.array_equal(direct.expansions, run.expansions)


def test_prepare_planners_fails_early_on_missing_weights():
    with pytest.raises(upathfinder.WeightsError):
        prepare_planners(["astar", "upath:definitely-not-shipped"])


# ------------------------------------------------------------------------------------------------ report


def test_report_helpers():
    assert planner_label("upath:upath-beta-64-noskip-nomask") == "UPath (Beta, no skips, no mask)"
    assert planner_label("wastar:1.5") == "WA* (w=1.5)"
    kind, lam = crossover(1.01, 0.45, 1.10, 0.30)  # paper-like: UPath cheaper paths, WA* fewer expansions
    assert kind == "below" and lam == pytest.approx(0.09 / (0.09 + 0.15))
    assert crossover(1.0, 0.5, 1.0, 0.5) == ("tie", None)
    assert crossover(1.2, 0.9, 1.0, 0.3) == ("always", None)
    assert crossover(1.2, 0.2, 1.0, 0.3)[0] == "above"
    assert frontier_gap([(1.0, 1.0), (0.4, 0.1)], 0.2) is None


def _md_table_after(text: str, marker: str) -> list[list[str]]:
    """The first Markdown table after ``marker``: header row, then the body rows (cells stripped)."""
    lines = text.split(marker, 1)[1].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    block = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        block.append([c.strip() for c in line.strip().strip("|").split("|")])
    return [block[0], *block[2:]]


def test_report_writes_files_and_numbers_match_json(upf_small, tmp_path, capsys, one_torch_thread):
    s = upf_small.select(per_topology=1)
    out = tmp_path / "rep"
    path = run_report(s, out, planners=["astar", "wastar:2", "transpath"], batch_sizes=[1, 2], workers=1,
                      timing_tasks=2, progress=False)
    assert path == out / "report.md"
    for png in ("per_topology.png", "frontier.png", "tradeoff.png", "runtime.png", "searches.png"):
        assert (out / png).stat().st_size > 1000, png
    text = path.read_text()
    j = json.loads((out / "eval.json").read_text())
    head, *rows = _md_table_after(text, "## Table 1: all topologies")
    assert head[:3] == ["planner", "key", "n"]
    assert [r[1].strip("`") for r in rows] == ["astar", "wastar:2", "transpath"]
    for row in rows:
        a = j["planners"][row[1].strip("`")]["all"]
        assert row[2] == str(a["n"])
        assert row[3] == f"{100 * a['optimal_found']:.2f}"
        assert row[4] == f"{100 * a['cost_ratio_mean']:.2f} ± {100 * a['cost_ratio_std']:.2f}"
        assert row[5] == f"{100 * a['exp_ratio_mean']:.2f} ± {100 * a['exp_ratio_std']:.2f}"
        assert row[6] == str(a["failures"]) and row[7] == f"{a['runtime_s']:.3f}"
    head, *rows = _md_table_after(text, "Crossovers:")
    assert rows[0][0] == "TransPath"
    for w in ("wastar:2", "wastar:10"):
        c = j["report"]["crossovers"]["transpath"][w]
        want = c["kind"] if c["lambda"] is None else f"λ {'<' if c['kind'] == 'below' else '>'} {c['lambda']:.2f}"
        assert rows[0][head.index(planner_label(w))] == want
    assert "2 kept tasks" in text and "inference dominates" in text
    assert f"{len(s)} tasks" in text and "torch" in text
    assert "wastar:1.1" in j["planners"] and j["report"]["runtime_vs_batch"]["tasks"] == 2
    # The runtime table names the inference backend and the machine.
    assert "| device | planner | backend | batch |" in text and "Machine: " in text
    assert j["report"]["runtime_vs_batch"]["backends"]["cpu"]["transpath"].startswith("torch")
    assert "TransPath" in capsys.readouterr().out  # Table 1 printed
