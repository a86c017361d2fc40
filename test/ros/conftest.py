"""Fixtures of the ROS tests: ``h``, an in-process ff-planner-node for a test module
(``planning_harness.Harness``: one node, its NLPs built once per module)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from planning_harness import Harness


@pytest.fixture(scope="module")
def h() -> Iterator[Harness]:
    harness = Harness()
    assert harness.wait(harness.node.idle, 120), "the node did not finish building its NLPs"
    strangers = harness.strangers()
    assert not strangers, f"other nodes on the harness's ROS domain {harness.domain_id}: {strangers}"
    yield harness
    harness.close()
