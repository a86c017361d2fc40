"""The node's deprecated parameter names (``ff_planner.online.param_aliases``, issue #24),
without ROS: an old name sets its new one and back, and disagreement is refused."""

from __future__ import annotations

import array

import pytest

from ff_planner.online.param_aliases import DEPRECATED, alias_conflict, deprecation_notice, with_aliases
from ff_planner.online.params import ALL_SPECS, SPECS, defaults, markdown_table, validate_changes

CURRENT = defaults()


def _valid(changes: dict) -> str | None:
    return validate_changes(CURRENT, changes, n_arm=4, frames={"grasp_tool"})


def test_every_old_name_is_declared_and_reads_as_its_new_one() -> None:
    names = {s.name for s in ALL_SPECS}
    assert {a.old for a in DEPRECATED} <= names and {a.new for a in DEPRECATED} <= {s.name for s in SPECS}
    for a in DEPRECATED:
        new = CURRENT[a.new] if a.index is None else CURRENT[a.new][a.index]
        assert CURRENT[a.old] == new, a.old
    assert "| `kappa2` | `kappa[1]` |" in markdown_table() and "removed in 0.4" in deprecation_notice("kappa2")


def test_an_old_name_sets_its_new_one_element_by_element() -> None:
    out = with_aliases({"kappa2": 0.5, "kappa3": 2}, CURRENT)
    assert out["kappa"] == [1.0, 0.5, 2.0] and out["kappa1"] == 1.0  # the batch's other elements, the current first one
    out = with_aliases({"target.grasp_point": array.array("d", [0.0, -1.0, 0.0])}, CURRENT)
    assert list(out["target.grasp_point_body"]) == [0.0, -1.0, 0.0]
    out = with_aliases({"nodes": 24, "kappa": [3.0, 0.0, 0.0]}, CURRENT)
    assert out["collocation_nodes"] == 24 and (out["kappa1"], out["kappa2"], out["kappa3"]) == (3.0, 0.0, 0.0)
    assert with_aliases({"tf_max_s": 9.0}, CURRENT) == {"tf_max_s": 9.0}  # nothing aliased: nothing added


def test_a_value_of_the_wrong_type_is_refused_under_the_name_given() -> None:
    assert "kappa" not in with_aliases({"kappa1": "high"}, CURRENT)
    assert _valid({"kappa1": "high"}) == "kappa1 must be a double, got str 'high'"
    assert _valid({"kappa1": -1.0}) == "kappa1 must be in [0, 1e+06], got -1"
    assert _valid({"kappa": [1.0, 2e6, 0.0]}) == "kappa[1] must be in [0, 1e+06], got 2e+06"
    assert _valid({"kappa": [1.0, 2.0]}) == "kappa must have 3 numbers, got 2"
    assert _valid({"collocation_nodes": 3}) == "collocation_nodes must be in [4, 200], got 3"
    assert _valid({"kappa2": 0.5}) is None and _valid({"target.feature_radius": 0.1}) is None


@pytest.mark.parametrize(
    ("changes", "conflict"),
    [
        ({"kappa1": 2.0, "kappa": [1.0, 0.0, 0.0]}, "kappa1 (deprecated: kappa[0]) is 2.0 but kappa[0] is 1.0"),
        ({"collocation_nodes": 20, "nodes": 30}, "collocation_nodes (deprecated: nodes) is 20 but nodes is 30"),
        ({"target.grasp_point": [0.0, 1.0, 0.0], "target.grasp_point_body": array.array("d", [0.0, -1.0, 0.0])}, "target.grasp_point"),
    ],
)
def test_both_names_disagreeing_in_one_batch_are_refused(changes: dict, conflict: str) -> None:
    assert conflict in (alias_conflict(changes) or "")
    assert conflict in (_valid(changes) or "")


def test_both_names_agreeing_are_accepted() -> None:
    agreeing = {"kappa1": 2.0, "kappa": [2.0, 0.0, 0.0], "target.grasp_point": [0.0, -1.0, 0.0]}
    agreeing["target.grasp_point_body"] = array.array("d", [0.0, -1.0, 0.0])
    assert alias_conflict(agreeing) is None and _valid(agreeing) is None
