"""The fixtures of the tests in this folder (once test_capture_ocp.py), shared by its modules (module scope: built once)."""

from __future__ import annotations

import pytest
from capture_cases import SCENARIOS

from ff_planner.model import load_chaser
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService


@pytest.fixture(scope="module")
def sc():
    return load_scenario(SCENARIOS / "paper_sc_target.yaml")


@pytest.fixture(scope="module")
def service(sc):
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    return PlanningService(chaser, PlannerSettings(nodes=sc.problem.nodes, step1_nodes=sc.problem.step1_nodes))


@pytest.fixture(scope="module")
def planner(service):
    return service.planner


@pytest.fixture(scope="module")
def base_input(sc, service):
    return request_from_scenario(sc, service.chaser)


@pytest.fixture(scope="module")
def sc_plan(service, base_input):
    return service.plan(base_input, name="paper_sc_target")


@pytest.fixture(scope="module")
def cacheless_planner(planar_chaser):
    """A planner of the paper's planar chaser with the default settings and no NLP cache."""
    from ff_planner.planner import Planner

    return Planner(planar_chaser, PlannerSettings(), nlp_cache=False)


@pytest.fixture(scope="module")
def cacheless_prepared(cacheless_planner):
    """The paper's S/C request prepared by ``cacheless_planner``."""
    return cacheless_planner.prepare(request_from_scenario(load_scenario(SCENARIOS / "paper_sc_target.yaml"), cacheless_planner.chaser))
