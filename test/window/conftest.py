"""The fixtures of the tests in this folder (once test/test_window.py), shared by its modules (session scope: built once)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import yaml
from window_cases import (
    BOX_SCENARIO,
    GRID_STEP_S,
    PAPER_TF_S,
    REVOLUTION_S,
    SCENARIO,
    _earlier,
)

from ff_planner.chaser_state import ChaserState, propagate
from ff_planner.model import load_chaser
from ff_planner.momentum import preload_base_velocity
from ff_planner.plan import Plan
from ff_planner.planner import default_tf_guess
from ff_planner.request import CaptureRequest
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.target import TargetMotion
from ff_planner.window import (
    WindowScreen,
)
from ff_planner.window_screen import screen_starts


# -- the cases -------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def sc():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="session")
def chaser(sc):
    return load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)


@pytest.fixture(scope="session")
def paper_request(sc, chaser) -> CaptureRequest:
    """The scenario as it is: state_time t_f."""
    return request_from_scenario(sc, chaser)


@pytest.fixture(scope="session")
def motion0(paper_request) -> TargetMotion:
    """The target's motion from the paper's start (t = 0 at the start, contact pose at t_f)."""
    st = dataclasses.replace(paper_request.target_state, t=PAPER_TF_S)
    return dataclasses.replace(paper_request, target_state=st).target_motion.retimed(0.0)


@pytest.fixture(scope="session")
def d50(chaser, paper_request, motion0) -> CaptureRequest:
    return _earlier(chaser, paper_request, motion0, 50.0)


@pytest.fixture(scope="session")
def max_lead(d50) -> float:
    """What plan_window passes as max_lead_s: the t_f guess (the scenario has none: the
    geometric mean of the bounds, sqrt(60) = 7.746 s)."""
    return default_tf_guess(d50.tf_min_s, d50.tf_max_s)


@pytest.fixture(scope="session")
def screen50(chaser, d50, max_lead) -> WindowScreen:
    return screen_starts(chaser, d50, 0.0, REVOLUTION_S, max_lead_s=max_lead)


@pytest.fixture(scope="session")
def service(chaser) -> PlanningService:
    """One service for the module (the scenario's settings: the CLI's NLPs, from the cache)."""
    svc = PlanningService(chaser, PlannerSettings(nodes=30, step1_nodes=20))
    svc.warm_up()
    return svc


@pytest.fixture(scope="session")
def plan50(service, d50) -> Plan:
    return service.plan_window(d50, horizon_s=REVOLUTION_S)


@pytest.fixture(scope="session")
def distance50(chaser, d50):
    """The grasp point's distance to the chaser's centre of mass on a 10 ms grid over 45-70 s
    of the D = 50 request, computed directly: TargetMotion.grasp and pinocchio.centerOfMass
    of the chaser propagated (``chaser_state.propagate``) from its pre-loaded state at t = 0."""
    v0 = preload_base_velocity(chaser, d50.q0, d50.target_motion.angular_momentum())
    state = propagate(chaser, ChaserState(0.0, d50.q0, v0), 45.0)
    times = 45.0 + GRID_STEP_S * np.arange(int(round(25.0 / GRID_STEP_S)) + 1)
    data = chaser.model.createData()
    motion = d50.target_motion
    dist = []
    for t in times:
        if t > state.stamp_s:
            state = propagate(chaser, state, t - state.stamp_s)
        com = np.array(pin.centerOfMass(chaser.model, data, state.q))
        dist.append(float(np.linalg.norm(motion.grasp(float(t))[0] - com)))
    return times, np.array(dist)


@pytest.fixture(scope="session")
def d100(chaser, paper_request, motion0) -> CaptureRequest:
    """100 s before the paper's start: the next pass of the grasp point (contacts from ~100.8 s)
    is reached by short approaches only from starts beyond a one-revolution horizon."""
    return _earlier(chaser, paper_request, motion0, 100.0)


@pytest.fixture(scope="session")
def d141(chaser, paper_request, motion0) -> CaptureRequest:
    """141 s before the paper's start (the streaming demo's D = 3 s a pass later): the pass is
    reached from within a one-revolution horizon only by an approach longer than t_f_max."""
    return _earlier(chaser, paper_request, motion0, 141.0)


@pytest.fixture(scope="session")
def box_request(tmp_path_factory, chaser) -> CaptureRequest:
    path = tmp_path_factory.mktemp("box") / "box.yaml"
    path.write_text(yaml.safe_dump(BOX_SCENARIO))
    return request_from_scenario(load_scenario(path), chaser)
