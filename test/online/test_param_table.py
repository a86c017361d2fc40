"""docs/ros.md's parameter table is generated from the node's parameter specs (issue #24: the
hand-written table had drifted from the code, e.g. ``target.feature_radius``)."""

from __future__ import annotations

import sys

from ff_planner.online.params import SPECS, TABLE_BEGIN, TABLE_END, markdown_table
from ff_planner.paths import repo_root

sys.path.insert(0, str(repo_root() / "tools"))
import param_table


def test_the_documented_table_is_the_generated_one() -> None:
    text = (repo_root() / "docs" / "ros.md").read_text()
    assert TABLE_BEGIN in text and TABLE_END in text
    documented = TABLE_BEGIN + text.split(TABLE_BEGIN, 1)[1].split(TABLE_END, 1)[0] + TABLE_END
    assert documented == markdown_table(), "docs/ros.md's parameter table is out of date: run tools/param_table.py"


def test_the_generator_sees_a_drifted_table_and_mends_it() -> None:
    text = (repo_root() / "docs" / "ros.md").read_text()
    drifted = text.replace("| `tf_max_s` | double | `60.0` |", "| `tf_max_s` | double | `90.0` |")
    assert drifted != text  # the row is there to drift
    assert param_table.updated(drifted) == text
    table = markdown_table()
    assert all(f"| `{s.name}` | {s.kind} |" in table for s in SPECS)
    assert "| `nodes` | int | `30` | [4, 200] |" in table  # the request schema's bounds
