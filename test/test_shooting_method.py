"""The shooting method through the whole pipeline (``PlannerSettings(method="shooting")``):
step 1 trapezoidal, step 2 by SQP on the stage-wise multiple-shooting NLP, states sampled by
integrating the piecewise-linear torques, every verification check, the plan file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ff_planner.errors import UsageError
from ff_planner.model import load_chaser
from ff_planner.ocp.compiled import compiled_stage
from ff_planner.ocp.problem import CaptureProblem
from ff_planner.ocp.shooting import rk4_stage
from ff_planner.paths import config_dir
from ff_planner.plan import Plan
from ff_planner.sampling import integrated_states
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.status import PlanStatus

SCENARIO = config_dir() / "scenarios" / "paper_sc_target.yaml"
PAPER_TF_S = 7.199


@pytest.fixture(scope="module")
def service() -> PlanningService:
    sc = load_scenario(SCENARIO)
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    return PlanningService(chaser, PlannerSettings(method="shooting", nodes=21, clearance_rows="smooth_min"))


@pytest.fixture(scope="module")
def request_(service):
    return request_from_scenario(load_scenario(SCENARIO), service.chaser)


@pytest.fixture(scope="module")
def plan(service, request_) -> Plan:
    return service.plan(request_, name="shooting")


@pytest.mark.slow
def test_a_shooting_plan_verifies_on_its_own_grid_and_round_trips(plan, tmp_path: Path) -> None:
    """The paper's S/C case: solved and every check passed on the first grid (20 intervals,
    no refinement round), t_f within 2.5 % of the paper method's optimum (measured 7.327 s:
    the rate bounds 2 % inside, ``stagewise.RATE_MARGIN``), |L_b(t_f)| under 1 % of |L_t|,
    the file's replay at contact within 2 mm / 2 mm/s (measured 0.03 mm), the joint rates within
    their limits on every sample (they bulged 6 % over with bounds at the knots only)."""
    assert plan.status is PlanStatus.SOLVED and plan.verification.passed, [c.name for c in plan.verification.checks if not c.passed]
    assert plan.solve.nodes == 21
    assert plan.tf == pytest.approx(PAPER_TF_S, rel=0.025)
    assert plan.summary.L_b_tf_ratio < 0.01
    assert plan.verification.check("file replay position").value <= 2e-3
    assert plan.verification.check("file replay velocity").value <= 2e-3
    assert plan.verification.check("joint rate limit (file replay)").value <= 0.0
    loaded = Plan.load(plan.save(tmp_path / "plan.json"))
    assert loaded.status is PlanStatus.SOLVED
    assert json.loads((tmp_path / "plan.json").read_text())["solve"]["method"] == "shooting"


def test_integrated_states_are_the_motion_between_the_knots(service, request_) -> None:
    """``integrated_states`` (RK4 at 5 ms) at the knots of states propagated by the NLP's own
    RK4 stage (4 steps of 50 ms, torques of about 0.5 N m, 4 s) agrees with them to the coarse
    steps' error (2e-4; measured 4.1e-5), and between the knots it is the motion, which the
    knots' linear interpolant misses by more than 1e-2 rad/s (measured 0.11): a plan sampled
    through the interpolant would not be the motion its torques make."""
    planner = service.planner
    prep = planner.prepare(request_)
    problem = planner.problem
    rng = np.random.default_rng(2)
    N, tf = 20, 4.0
    U = rng.normal(size=(problem.layout.nu, N + 1)) * 0.5
    knots = np.linspace(0.0, tf, N + 1)
    stage = rk4_stage(problem, 4)
    X = np.zeros((problem.layout.nx, N + 1))
    X[:, 0] = prep.x0
    for k in range(N):
        X[:, k + 1] = np.asarray(stage(X[:, k], U[:, k], U[:, k + 1], tf / N, prep.p_target).full()).ravel()
    mids = (knots[:-1] + knots[1:]) / 2
    t = np.sort(np.concatenate([knots, mids]))

    def torque(time_s: float) -> np.ndarray:
        return np.array([np.interp(time_s, knots, row) for row in U])

    Xi = integrated_states(problem, prep.x0, torque, t, prep.p_target)
    at_knots = np.isin(t, knots)
    assert np.max(np.abs(Xi[:, at_knots] - X)) <= 2e-4
    linear = np.array([np.interp(t[~at_knots], knots, row) for row in X])
    assert np.max(np.abs(Xi[problem.layout.arm_v][:, ~at_knots] - linear[problem.layout.arm_v])) > 1e-2


def test_the_shooting_method_refuses_a_stage_too_big_to_compile(tmp_path: Path) -> None:
    """The 3D 6-DoF chaser's stage Jacobian is ~4.5 M instructions (~100 MB of C): compiling
    it is refused at once, saying what to use instead, and nothing is written."""
    sc = load_scenario(config_dir() / "scenarios" / "sc_target_3d.yaml")
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    with pytest.raises(UsageError, match="chebyshev_lobatto"):
        compiled_stage(CaptureProblem(chaser), 4, inner_rates=True, directory=tmp_path)
    assert not any(tmp_path.iterdir())


def test_the_settings_name_the_fallback_of_the_shooting_method_only() -> None:
    """A shooting step 2 has the paper's method as its fallback (Chebyshev-Lobatto on at least
    30 nodes, one clearance row per pair), built by ``warm_up`` with the two steps; the paper's
    method has none."""
    shooting = PlannerSettings(method="shooting", nodes=21, clearance_rows="smooth_min")
    fallback = shooting.fallback_key()
    assert fallback is not None and fallback.method == "chebyshev_lobatto" and fallback.nodes == 30
    assert fallback.clearance_rows == "pairs" and fallback.objective == "bolza"
    assert shooting.fallback_key(45).nodes == 45
    assert shooting.keys == (shooting.step1_key, shooting.step2_key, fallback)
    default = PlannerSettings()
    assert default.fallback_key() is None and default.keys == (default.step1_key, default.step2_key)


@pytest.mark.slow
def test_a_shooting_step_that_does_not_converge_hands_over_to_the_paper_method(request_, monkeypatch) -> None:
    """With the SQP stopped after 2 full steps (it needs 26-38 on this case) the step-1
    solution goes to the paper's Chebyshev-Lobatto step 2, whose plan is solved and verified:
    without the fallback this plan would be unsolved."""
    import ff_planner.planner as planner_module

    monkeypatch.setattr(planner_module, "SHOOTING_MAX_ITER", 2)
    sc = load_scenario(SCENARIO)
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    said: list[str] = []
    service = PlanningService(chaser, PlannerSettings(method="shooting", nodes=21, clearance_rows="smooth_min"), progress=said.append)
    plan = service.plan(request_, name="fallback")
    assert any("the paper's method takes over" in line for line in said), said
    assert plan.status is PlanStatus.SOLVED and plan.verification.passed, [c.name for c in plan.verification.checks if not c.passed]
    assert plan.solve.method == "chebyshev_lobatto" and plan.solve.nodes == 30
    assert plan.tf == pytest.approx(PAPER_TF_S, rel=0.01)


@pytest.mark.slow
def test_a_shooting_motion_over_its_limits_is_not_resampled_finer(service, request_, monkeypatch) -> None:
    """When the motion itself fails a check (here: the joint rates, re-simulated and in the
    file, forced to fail), a shooting plan's samples, which are that motion, are not halved
    in spacing (each halving re-verifies, ~10 s over three): one verification per round.
    A file-replay failure alone is still resampled (two verifications: it passes on the
    denser samples)."""
    import dataclasses

    import ff_planner.refinement as refinement_module
    from ff_planner.verify import verify_plan

    calls: list[int] = []

    def failing(names: set[str]):
        def verify(*args, **kwargs):
            v = verify_plan(*args, **kwargs)
            calls.append(len(args[4].t))  # verify_plan(chaser, target, q0, v0, samples, ...)
            if len(calls) > 1 and "joint rate limit" not in names:
                return v  # the file-replay failure mended by denser samples
            checks = [dataclasses.replace(c, passed=False) if c.name in names else c for c in v.checks]
            return dataclasses.replace(v, passed=False, checks=checks)

        return verify

    monkeypatch.setattr(refinement_module, "verify_plan", failing({"joint rate limit", "joint rate limit (file replay)"}))
    plan = service.plan(request_, name="over", max_refined_nodes=21)
    assert plan.status is not PlanStatus.SOLVED
    assert len(calls) == 1
    calls.clear()
    monkeypatch.setattr(refinement_module, "verify_plan", failing({"joint rate limit (file replay)"}))
    plan = service.plan(request_, name="resampled", max_refined_nodes=21)
    assert len(calls) == 2 and calls[1] > calls[0]
    assert plan.status is PlanStatus.SOLVED


@pytest.mark.slow
def test_a_same_start_warm_start_of_the_shooting_method_runs_once(service, request_, plan, monkeypatch) -> None:
    """The low-barrier attempt is IPOPT's: a shooting step 2 warm from a plan of the same start is
    one SQP attempt within its budget (two attempts would run the same SQP twice: with
    ``NEAR_MAX_ITER`` at 1 the first would stop and the second start over)."""
    import ff_planner.planner as planner_module

    monkeypatch.setattr(planner_module, "NEAR_MAX_ITER", 1)
    heard: list[str] = []
    monkeypatch.setattr(service.planner, "_say", heard.append)
    again = service.plan(request_, warm_start=plan, warm_same_start=True)
    assert again.status is PlanStatus.SOLVED and again.solve.warm_started
    assert sum("step 2 (warm start)" in line for line in heard) == 1, heard
    assert not any("low barrier" in line for line in heard), heard
