"""The verifier on wrong plans: each wrong input fails the check that names it (a checker
tested only on good plans could pass anything)."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest

from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.sampling import sample_count, sample_solution, solution_torque
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.verify import VerifyTolerances, verify_plan


@pytest.fixture(scope="module")
def solved():
    sc = load_scenario(config_dir() / "scenarios" / "paper_sc_target.yaml")
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    service = PlanningService(chaser, PlannerSettings())
    request = request_from_scenario(sc, chaser)
    planner = service.planner
    outcome = planner.solve(request)
    assert outcome.success
    samples = sample_solution(planner.problem, outcome, sample_count(outcome.final.solution.tf, 0.01))
    q0 = planner.problem.configuration(outcome.x0).full().ravel()
    return chaser, request, outcome, samples, q0


def _verify(solved, **change):
    chaser, request, outcome, samples, q0 = solved
    args = {"target": outcome.target, "q0": q0, "v0": outcome.v0, "samples": samples, "tau_of_t": solution_torque(outcome)}
    args.update(change)
    # the checker's logic at its default tolerances (issue #8's: 2 mm, 2 mm/s, 0.5 deg,
    # 0.05 deg/s, limits 1e-6)
    tol = change.get("tol", VerifyTolerances())
    return verify_plan(chaser, args["target"], args["q0"], args["v0"], args["samples"], tol, request.limits(chaser), tau_of_t=args["tau_of_t"])


def _failed(v) -> set[str]:
    return {c.name for c in v.checks if not c.passed}


def test_the_good_plan_passes_every_check(solved) -> None:
    v = _verify(solved)
    assert v.passed, v.failures
    names = {c.name for c in v.checks}
    assert {"grasp position", "approach axis", "angular rate", "initial momentum", "file replay position", "clearance"} <= names
    assert all(c.value <= c.tolerance for c in v.checks if c.name != "clearance")


def test_scaled_torques_miss_the_grasp(solved) -> None:
    _, _, outcome, samples, _ = solved
    torque = solution_torque(outcome)
    v = _verify(solved, tau_of_t=lambda t: 1.02 * torque(t), samples=dc.replace(samples, tau=1.02 * samples.tau))
    assert not v.passed
    assert {"grasp position", "file replay position"} <= _failed(v)


def test_a_sample_over_a_rate_limit(solved) -> None:
    chaser, _, _, samples, _ = solved
    v_arm = samples.v_arm.copy()
    v_arm[100, 1] = 1.02 * chaser.v_arm_limit[1]  # 2 % over
    v = _verify(solved, samples=dc.replace(samples, v_arm=v_arm))
    assert _failed(v) == {"joint rate limit"}
    assert "joint_2" in v.check("joint rate limit").detail


def test_a_wrong_preload(solved) -> None:
    _, _, outcome, _, _ = solved
    v = _verify(solved, v0=0.9 * outcome.v0)
    assert "initial momentum" in _failed(v)


def test_a_wrong_tool_axis(solved) -> None:
    _, _, outcome, _, _ = solved
    body = outcome.target.body
    theta = np.radians(2.0)  # the feature's axis turned by 2 deg in the plane
    c, s = np.cos(theta), np.sin(theta)
    axis = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ body.approach_axis_body
    wrong = dc.replace(outcome.target, body=dc.replace(body, approach_axis_body=axis))
    v = _verify(solved, target=wrong)
    assert _failed(v) == {"approach axis"}
    assert v.check("approach axis").value == pytest.approx(2.0, abs=0.05)


def test_a_colliding_target(solved) -> None:
    _, _, outcome, _, _ = solved
    big = dc.replace(outcome.target.body, size=(2.0, 6.0, 2.0))  # reaches into the arm's path
    v = _verify(solved, target=dc.replace(outcome.target, body=big))
    assert "clearance" in _failed(v)
    assert "target_body" in v.check("clearance").detail


def test_gross_tolerances_catch_gross_errors(solved) -> None:
    _, _, outcome, samples, _ = solved
    torque = solution_torque(outcome)
    gross = VerifyTolerances.gross()
    assert gross.grasp_position_m == 0.03 and VerifyTolerances().grasp_position_m == 0.002
    v = _verify(solved, tol=gross, tau_of_t=lambda t: 1.2 * torque(t), samples=dc.replace(samples, tau=1.2 * samples.tau))
    assert {"grasp position", "file replay position"} <= _failed(v)
    assert _verify(solved, tol=gross).passed


def test_a_grasp_feature_reaching_past_the_gripper_is_hit_by_the_arm(solved) -> None:
    """The plan was made around a 5 cm nozzle whose tip the gripper holds; a nozzle 0.7 m
    longer (its tip 0.7 m further out along the approach axis) runs through the gripper into
    the link behind it: the clearance check fails naming the feature and that link. The
    gripper's own body, which must touch the feature, is never counted."""
    _, _, outcome, _, _ = solved
    body = outcome.target.body
    assert body.has_feature
    g, a, _ = body.feature_segment()
    longer = dc.replace(body, grasp_point_body=g - 0.7 * a, feature_radius=0.1)
    v = _verify(solved, target=dc.replace(outcome.target, body=longer))
    assert "clearance" in _failed(v)
    detail = v.check("clearance").detail
    assert "target_feature" in detail and "link_3" in detail, detail
