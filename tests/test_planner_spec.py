"""The typed planner spec: one parser, a registry of kinds, and everything generated from it (help, the viewer's
menu, report labels, equal-bound names)."""

from __future__ import annotations

import numpy as np
import pytest

from upathfinder.errors import InputError
from upathfinder.eval.bounds import _names
from upathfinder.eval.labels import planner_label
from upathfinder.planners import (
    KINDS,
    AStarPlanner,
    BoundedPlanner,
    FocalPlanner,
    LearnedPlanner,
    PlannerKind,
    PlannerSpec,
    get_planner,
    planner_help,
    register_kind,
)
from upathfinder.view.api import ViewData, planner_menu, planner_names, shipped_weights


@pytest.mark.parametrize("name, kind, number, weights", [
    ("astar", "astar", None, None),
    ("WASTAR: 2.50", "wastar", 2.5, None),
    ("upath", "upath", None, None),
    ("upath:", "upath", None, None),
    ("upath:dir/w.safetensors", "upath", None, "dir/w.safetensors"),
    ("bounded:1.05", "bounded", 1.05, None),
    ("focal-h:2:upath-beta-64", "focal-h", 2.0, "upath-beta-64"),
    ("focal:1.1:C:/w.safetensors", "focal", 1.1, "C:/w.safetensors"),  # the rest of the name is the weights
])
def test_parse_and_round_trip(name, kind, number, weights):
    spec = PlannerSpec.parse(name)
    assert (spec.kind, spec.number, spec.weights) == (kind, number, weights)
    assert PlannerSpec.parse(str(spec)) == spec
    assert str(get_planner(name).name) == name  # a planner keeps the name as given


@pytest.mark.parametrize("name, msg", [
    ("astar:3", "astar takes no argument"),
    ("oracle:upath", "oracle takes no argument"),
    ("wastar", "give a weight, e.g. wastar:2"),
    ("wastar:1:upath", "wastar takes no weights"),
    ("bounded:inf", "bound must be a finite number >= 1"),
])
def test_bad_names_are_one_line_errors(name, msg):
    with pytest.raises(InputError, match=msg) as e:
        PlannerSpec.parse(name)
    assert "\n" not in str(e.value) and repr(name) in str(e.value)


def test_spec_objects_validate_their_number_by_the_core_rule():
    with pytest.raises(InputError, match="weight must be a finite number >= 1"):
        PlannerSpec("wastar", 0.5)
    with pytest.raises(InputError, match="give a bound"):
        PlannerSpec("focal")
    with pytest.raises(InputError, match="takes no number"):
        PlannerSpec("astar", 2.0)
    assert str(PlannerSpec("wastar", 1.0 + 1e-12)) == f"wastar:{1.0 + 1e-12!r}"  # :g would round it away


def test_every_menu_name_builds_and_passes_the_viewers_rule():
    """Every entry of the viewer's planner list is a working name that loads shipped weights only."""
    allowed = set(shipped_weights())
    names = planner_names()
    assert len(names) == len(set(names))
    kinds = {k["kind"]: k for k in planner_menu()["kinds"]}
    assert list(kinds) == list(KINDS)
    for name in names:
        p = get_planner(name)
        assert set(p.weights_used()) <= allowed, name
        spec = PlannerSpec.parse(name)
        assert (spec.number is not None) == bool(kinds[spec.kind]["number"])
    for w in planner_menu()["weights"]:
        assert f"bounded:1.05:{w}" in names and f"upath:{w}" in names


def test_viewer_refuses_a_guide_loading_a_file():
    data = ViewData()
    for name in ["upath:/etc/hosts", "focal:1.1:/etc/hosts", "bounded:1.05:../x.safetensors"]:
        with pytest.raises(InputError, match="shipped weights only"):
            data.planner(name)


def test_weights_used():
    assert AStarPlanner("a").weights_used() == ()
    assert get_planner("transpath").weights_used() == ("transpath",)
    guide = LearnedPlanner("g", weights="upath-beta-64")
    assert BoundedPlanner("b", bound=1.1, guide=guide).weights_used() == ("upath-beta-64",)
    assert FocalPlanner("f", bound=1.1, guide=get_planner("oracle")).weights_used() == ()


def test_labels_and_equal_bound_names_come_from_the_spec():
    assert planner_label("WASTAR:2.0") == "WA* (w=2)"
    assert planner_label("upath:") == "UPath"
    assert planner_label("my planner") == "my planner"
    assert _names(1.05, None) == ("wastar:1.05", "bounded:1.05", "focal:1.05")
    assert _names(2.0, "upath-beta-64") == ("wastar:2", "bounded:2:upath-beta-64", "focal:2:upath-beta-64")
    for name in _names(1.5, "w"):
        assert str(PlannerSpec.parse(name)) == name


def test_a_registered_kind_works_everywhere():
    kind = PlannerKind("reverse-test", lambda spec, name, o: AStarPlanner(name, spec.number), number="weight",
                       placeholder="W", check=float, default=3.0, summary="test kind")
    register_kind(kind)
    try:
        p = get_planner("reverse-test:4")
        assert p.weight == 4.0 and p.plan(np.zeros((3, 3), bool), (0, 0), (2, 2)).found
        assert "reverse-test:W" in planner_help()
        assert "reverse-test:3" in planner_names()
    finally:
        del KINDS["reverse-test"]
    with pytest.raises(InputError, match="unknown planner"):
        get_planner("reverse-test:4")
    with pytest.raises(InputError, match="lower-case word"):
        register_kind(PlannerKind("Bad:Kind", kind.build))
