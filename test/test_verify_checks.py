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
from ff_planner.verify import Check, Remedy, VerifyTolerances, verify_plan


@pytest.fixture(scope="module")
def pipeline():
    """(service, request, outcome) of the paper's S/C case, planned as the paper does (clearance
    pairs in step 1 too: the 7.249 s optimum, whose 10 ms samples replay within 0.21 mm; the
    measured numbers below are of it)."""
    sc = load_scenario(config_dir() / "scenarios" / "paper_sc_target.yaml")
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    service = PlanningService(chaser, PlannerSettings(step1_clearance_rows="pairs"))
    request = request_from_scenario(sc, chaser)
    outcome = service.planner.solve(request)
    assert outcome.success
    return service, request, outcome


@pytest.fixture(scope="module")
def solved(pipeline):
    service, request, outcome = pipeline
    planner = service.planner
    samples = sample_solution(planner.problem, outcome, sample_count(outcome.final.solution.tf, 0.01))
    q0 = planner.problem.configuration(outcome.x0, outcome.p_target).full().ravel()
    return service.chaser, request, outcome, samples, q0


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


@pytest.mark.slow
def test_the_good_plan_passes_every_check(solved) -> None:
    v = _verify(solved)
    assert v.passed, v.failures
    names = {c.name for c in v.checks}
    assert {"grasp position", "approach axis", "angular rate", "initial momentum", "file replay position", "clearance"} <= names
    assert {"file replay path", "joint position limit (file replay)", "joint rate limit (file replay)"} <= names
    assert all(c.value <= c.tolerance for c in v.checks if c.name != "clearance")
    # CONTRACTS.md: the file reproduces the solution within 1 mm at the grasp frame, all along
    path = v.check("file replay path")
    assert path.tolerance == 1e-3 and 0.0 < path.value < 1e-3 and path.unit == "m"
    assert "at t = " in path.detail


def _coarse(pipeline, n: int):
    """The same solution on ``n`` samples (the service samples at >= 201, every 10 ms)."""
    service, _, outcome = pipeline
    return sample_solution(service.planner.problem, outcome, n)


def test_coarse_samples_fail_the_file_replay_path(pipeline, solved) -> None:
    # 41 samples of a 7.25 s plan (181 ms apart): the solution itself re-simulates as well
    # as ever, but the file, its torques interpolated linearly, does not: centimetres off
    # the solution's path, and over a rate limit the solution keeps 0.5 % inside
    # (measured: 47 mm, 20 % over)
    v = _verify(solved, samples=_coarse(pipeline, 41))
    failed = _failed(v)
    assert {"file replay path", "joint rate limit (file replay)"} <= failed
    assert not failed & {"grasp position", "grasp velocity", "joint rate limit", "joint rate limit (re-simulated)"}
    assert v.check("file replay path").value > 1e-3
    assert v.limit_excess["joint rate (file replay)"] > 1e-6 >= v.limit_excess["joint rate (re-simulated)"]


def test_the_path_check_catches_what_the_contact_checks_miss(pipeline, solved) -> None:
    # 301 samples (24 ms apart): at t_f the replay is within the 2 mm contact tolerance
    # (measured 0.93 mm) but on its way it strays more than the contract's 1 mm from the
    # solution (measured 1.23 mm), which only the path check sees (and the tool's angular
    # rate at contact, measured 0.21 deg/s: the next test)
    v = _verify(solved, samples=_coarse(pipeline, 301))
    assert v.check("file replay position").passed
    assert _failed(v) == {"file replay path", "file replay angular rate"}
    assert v.check("file replay path").value > 1e-3


def test_the_file_replay_is_held_to_the_tools_angular_rate_and_axis_at_contact(pipeline, solved) -> None:
    # 401 samples (18 ms apart): the replay meets the grasp point (0.53 mm, 0.60 mm/s) and
    # follows the solution's path (0.69 mm), but the tool turns at 0.12 deg/s against the
    # feature at contact (0.05 allowed), which only the replay's angular-rate check sees;
    # at 121 samples (60 ms) its approach axis is 0.84 deg off (0.5 allowed) where the
    # solution's own is on it
    v = _verify(solved, samples=_coarse(pipeline, 401))
    assert _failed(v) == {"file replay angular rate"}
    rate = v.check("file replay angular rate")
    assert rate.unit == "deg/s" and rate.tolerance == 0.05 and 0.08 < rate.value < 0.2
    assert "torque samples every" in rate.detail
    assert v.check("angular rate").passed and v.check("angular rate").value < 0.01
    v = _verify(solved, samples=_coarse(pipeline, 121))
    assert {"file replay approach axis", "file replay angular rate"} <= _failed(v)
    assert v.check("approach axis").passed and 0.6 < v.check("file replay approach axis").value < 1.2


def test_a_file_replay_over_a_position_limit(solved) -> None:
    # limits hugging the plan's own joint envelope (1 mrad to spare): the plan and its
    # re-simulation keep inside; a file whose torques are 10 % off drifts out
    chaser, request, outcome, samples, q0 = solved
    lim = request.limits(chaser)
    tight = dc.replace(lim, q_lower=samples.q_arm.min(axis=0) - 1e-3, q_upper=samples.q_arm.max(axis=0) + 1e-3)
    wrong_file = dc.replace(samples, tau=1.1 * samples.tau)
    v = verify_plan(chaser, outcome.target, q0, outcome.v0, wrong_file, VerifyTolerances(), tight, tau_of_t=solution_torque(outcome))
    failed = _failed(v)
    assert "joint position limit (file replay)" in failed
    assert not failed & {"joint position limit", "joint position limit (re-simulated)", "grasp position"}


def test_without_the_solution_interpolant_no_file_replay_runs(solved) -> None:
    # then the samples interpolated linearly are the re-simulation itself
    chaser, request, outcome, samples, q0 = solved
    v = verify_plan(chaser, outcome.target, q0, outcome.v0, samples, VerifyTolerances(), request.limits(chaser))
    names = {c.name for c in v.checks}
    assert not {n for n in names if "file replay" in n}
    assert "joint rate (file replay)" not in v.limit_excess


def test_tolerances_round_trip_and_older_files_load() -> None:
    tol = VerifyTolerances.gross()
    assert tol.file_replay_path_m == 0.03 and VerifyTolerances.strict().file_replay_path_m == 1e-3
    assert VerifyTolerances.from_dict(tol.to_dict()) == tol
    older = VerifyTolerances().to_dict()
    del older["file_replay_path_m"]  # plan files written before the path check
    assert VerifyTolerances.from_dict(older) == VerifyTolerances()
    assert VerifyTolerances.from_dict({**older, "a_later_field": 1.0}) == VerifyTolerances()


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
    assert _failed(v) == {"approach axis", "file replay approach axis"}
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


def test_each_check_says_what_mends_it(solved) -> None:
    # the service acts on Check.remedy (it matched name strings across two modules before)
    v = _verify(solved)
    remedy = {c.name: c.remedy for c in v.checks}
    assert all(r is Remedy.SAMPLES for n, r in remedy.items() if n.startswith("file replay") or n.endswith("(file replay)"))
    for n in (
        "grasp position",
        "grasp velocity",
        "approach axis",
        "angular rate",
        "joint rate limit",
        "joint torque limit",
        "joint rate limit (re-simulated)",
    ):
        assert remedy[n] is Remedy.NODES, n
    for n in ("initial momentum", "momentum drift", "clearance"):
        assert remedy[n] is Remedy.NONE, n
    c = v.check("file replay angular rate")
    assert Check.from_dict(c.to_dict()) == c and c.to_dict()["remedy"] == "samples"
    assert Check.from_dict({k: w for k, w in c.to_dict().items() if k != "remedy"}).remedy is Remedy.NONE  # older plan files
