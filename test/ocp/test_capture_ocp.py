"""The paper cases planned and verified: the ideal momentum distribution, active bounds, the plan file and CLI, NLPs built once."""

from __future__ import annotations

import dataclasses as dc
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from capture_cases import SCENARIOS, _assert_verified

from ff_planner.errors import RequestError
from ff_planner.model import load_chaser
from ff_planner.planner import LIMIT_BACKOFF, default_tf_guess
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.status import PlanStatus
from ff_planner.transcription import get_transcription


@pytest.mark.slow
def test_generic_spacecraft_reaches_the_ideal_distribution(sc_plan) -> None:
    _assert_verified(sc_plan)
    L_t = np.asarray(sc_plan.momentum.L_t)
    assert np.linalg.norm(sc_plan.momentum.L_b[-1]) <= 0.05 * np.linalg.norm(L_t)  # Eq. 7
    assert sc_plan.summary.eq6_satisfied
    # Eq. 12 at t_0: L_c(t_0) = L_b(t_0) = -L_t, arm at rest
    np.testing.assert_allclose(sc_plan.momentum.L_b[0], -L_t, atol=1e-6)
    np.testing.assert_allclose(sc_plan.v_arm[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(sc_plan.q_arm[0], np.radians([-60, 45, 45, -30]), atol=1e-9)


@pytest.mark.slow
def test_the_paper_cases_pass_the_strict_tolerances(sc_plan, service) -> None:
    # issue #8: numerical consistency (2 mm, 2 mm/s, 0.5 deg, 0.05 deg/s, limits 1e-6 on every sample)
    from ff_planner.verify import VerifyTolerances

    for name in ("paper_sc_target", "paper_vega_rb"):
        s = load_scenario(SCENARIOS / f"{name}.yaml")
        plan = service.plan(request_from_scenario(s, service.chaser), tolerances=VerifyTolerances.strict())
        assert plan.solved, plan.status_text
        assert all(c.passed for c in plan.verification.checks)


def test_reproduction_numbers(sc_plan, service) -> None:
    # docs/reproduction.md, generic S/C target: t_f and the ideal distribution
    assert sc_plan.tf == pytest.approx(7.1988, abs=2e-3)
    assert sc_plan.summary.L_b_tf_ratio <= 1e-3
    # Delta v, paper model, against the hand formula and the paper's 0.1 / 0.4016 m/s
    L_t = float(np.linalg.norm(sc_plan.momentum.L_t))
    m_c = service.chaser.total_mass
    dv = sc_plan.delta_v
    assert dv.paper_model.method_mps == pytest.approx(L_t / (m_c * 0.5), rel=1e-12)
    assert dv.paper_model.method_mps == pytest.approx(0.1, rel=0.02)
    assert dv.paper_model.sync_mps == pytest.approx(0.4016, rel=0.05)
    assert dv.method_mps == pytest.approx(L_t / (m_c * 1.0), rel=1e-12)  # physical: r_acs = 1 m
    assert dv.sync_mps > dv.paper_model.sync_mps  # the fly-around and the de-tumble cost more


def test_vega_rocket_body_satisfies_eq6(service) -> None:
    vega = load_scenario(SCENARIOS / "paper_vega_rb.yaml")
    plan = service.plan(request_from_scenario(vega, service.chaser))
    _assert_verified(plan)
    L_t = np.asarray(plan.momentum.L_t)
    L_bm = plan.momentum.L_bm[-1]
    assert np.linalg.norm(L_bm) <= np.linalg.norm(L_t) and L_bm @ L_t < 0
    assert plan.summary.L_b_tf_ratio > 0.05  # the paper's partial distribution
    # docs/reproduction.md: t_f and |L_b(t_f)| / |L_t| of the Vega case
    assert plan.tf == pytest.approx(5.0260, abs=2e-3)
    assert plan.summary.L_b_tf_ratio == pytest.approx(0.5679, abs=2e-3)


def test_active_rate_bound_and_eq6(sc_plan, planner) -> None:
    # The ideal case sits on Eq. 6's first inequality, |L_bm(t_f)| = |L_t|, and on a rate bound.
    L_t = np.linalg.norm(sc_plan.momentum.L_t)
    assert np.linalg.norm(sc_plan.momentum.L_bm[-1]) == pytest.approx(L_t, rel=0.01)
    peak_rate = np.abs(sc_plan.v_arm).max(axis=0)
    # the NLP holds the limits LIMIT_BACKOFF inside the URDF's, so that no sample exceeds them
    assert np.any(np.abs(peak_rate / planner.chaser.v_arm_limit - (1 - LIMIT_BACKOFF)) < 0.001)
    assert np.all(peak_rate <= planner.chaser.v_arm_limit)


def test_active_torque_bound(service, base_input) -> None:
    plan = service.plan(dc.replace(base_input, tau_limit=np.full(4, 3.0)))
    _assert_verified(plan)
    # active at the backed-off bound (the interpolant may rise a little above it between the
    # points where it is imposed), and within the true limit on every sample
    assert 3.0 * (1 - LIMIT_BACKOFF) * (1 - 1e-3) <= np.abs(plan.tau).max() <= 3.0


@pytest.mark.slow
def test_active_time_bound(service, base_input, sc_plan) -> None:
    assert sc_plan.tf > 6.5
    plan = service.plan(dc.replace(base_input, tf_max_s=6.0))
    _assert_verified(plan)
    assert plan.tf == pytest.approx(6.0, abs=1e-6)


def test_active_kinetic_energy_bound(service, base_input, sc_plan) -> None:
    assert sc_plan.summary.kinetic_energy_tf_j > 1.6
    plan = service.plan(dc.replace(base_input, kinetic_energy_max_j=1.5))
    _assert_verified(plan)
    assert plan.summary.kinetic_energy_tf_j == pytest.approx(1.5, rel=1e-3)


def test_active_joint_position_bound(service, base_input, sc_plan) -> None:
    # joint_1's cap set 10 deg below the highest it reaches unconstrained (-20.9 deg on the
    # default pipeline's optimum, +5.2 deg on another; the path depends on the local optimum,
    # so the cap follows the plan): the plan keeps it below the backed-off cap on every sample
    # and along the re-simulation. The test asserts the bound, not the path.
    unconstrained = float(sc_plan.q_arm[:, 0].max())
    upper = service.chaser.q_arm_upper.copy()
    upper[0] = unconstrained - np.radians(10.0)
    plan = service.plan(dc.replace(base_input, q_arm_upper=upper))
    _assert_verified(plan)
    span = max(abs(service.chaser.q_arm_lower[0]), abs(upper[0]))
    assert plan.q_arm[:, 0].max() <= upper[0] - LIMIT_BACKOFF * span + np.radians(0.05)
    assert plan.verification.limit_excess["joint position (re-simulated)"] <= 1e-6


def test_active_collision_constraint(service, planner, base_input) -> None:
    # The target body's clearance, made active by a 15 cm margin. Without the nozzle: with
    # it, the 15 cm margin around the nozzle bends the approach so much that the single
    # 30-node Chebyshev polynomial no longer follows the dynamics (re-simulated grasp error
    # 5 cm, verification_failed; measured, see issue #9's notes on the transcription).
    # Checked at the gross tolerances: this 11.7 s approach along the clearance is beyond the
    # single Chebyshev polynomial at 2 mm even on 60 nodes (measured after the service's
    # refinement: re-simulated rate 1.4 % over its limit, file replay 25 mm; issue #9).
    from ff_planner.verify import VerifyTolerances

    margin = 0.15
    # from the first t_f guess of 20 s: from the default (7.7 s) the optimum is a 7.25 s
    # approach that keeps clear of the target by more than the margin
    request = dc.replace(base_input, collision_margin_m=margin, tf_guess_s=20.0, target_body=dc.replace(base_input.target_body, feature_radius=0.0))
    # (The planar chaser's step 1 starts from coasting. From the reaching guess, tried for it in
    # issue #12, the same 11.75 s approach's plan file overshot joint_4's rate limit by 19.7 %
    # under linear torques, measured: the check below caught it.)
    tolerances = dc.replace(VerifyTolerances.gross(), limit_relative=0.02)  # re-simulated rate: 1.44 % over
    plan = service.plan(request, tolerances=tolerances)
    _assert_verified(plan, pos_tol=0.03, vel_tol=0.01, limit_tol=0.02)
    outcome = planner.solve(request, step2_nodes=plan.solve.nodes)  # to read the NLP's own clearances
    sol = outcome.final.solution
    assert sol.tf == pytest.approx(plan.tf, rel=1e-3)
    tau = get_transcription(outcome.final.method, outcome.final.nodes).tau
    clear = np.array(
        [planner.problem.clearance(sol.X[:, k], tau[k] * sol.tf, sol.tf, outcome.p_target, margin).full().ravel() for k in range(len(tau))]
    )
    assert clear.min() == pytest.approx(0.0, abs=1e-5)  # active at a node
    assert plan.verification.min_clearance_m > margin * 0.5  # coal, exact geometry


def test_nlp_is_built_once(service, planner, base_input) -> None:
    before = dict(planner._nlps)
    service.plan(dc.replace(base_input, kappa=(1.0, 0.03, 0.001)))
    assert planner._nlps.keys() == before.keys()
    assert all(planner._nlps[k] is before[k] for k in before)


def test_unreachable_grasp_point_is_infeasible_before_solving(service, base_input) -> None:
    far = dc.replace(base_input.target_state, com_position=np.array([0.3, 12.0, 0.0]))
    plan = service.plan(dc.replace(base_input, target_state=far))
    assert plan.status is PlanStatus.INFEASIBLE and plan.solve.iterations == 0
    assert plan.diagnosis and plan.diagnosis[0].startswith("reach:")


@pytest.mark.slow
def test_first_tf_guess_is_the_geometric_mean_of_the_bounds(planner, base_input) -> None:
    assert default_tf_guess(1.0, 60.0) == pytest.approx(60.0**0.5, rel=1e-12)
    assert default_tf_guess(4.0, 4.0) == pytest.approx(4.0)
    assert default_tf_guess(0.0, 100.0) == pytest.approx(0.1**0.5, rel=1e-12)  # t_min 0 taken as 1 ms
    outcome = planner.solve(dc.replace(base_input, tf_min_s=2.0, tf_max_s=50.0))
    assert outcome.step1 is not None and outcome.step1.tf_guesses[0] == pytest.approx(10.0, rel=1e-12)
    outcome = planner.solve(dc.replace(base_input, tf_guess_s=6.5))  # the request's own guess
    assert outcome.step1 is not None and outcome.step1.tf_guesses[0] == 6.5
    for bad in (float("nan"), -1.0, 0.0):
        with pytest.raises(RequestError, match="tf_guess_s"):
            planner.prepare(dc.replace(base_input, tf_guess_s=bad))


@pytest.mark.slow
def test_too_short_a_manoeuvre_is_infeasible_for_ipopt(service, base_input) -> None:
    # reachable, but not within 1.5 s at 15 deg/s: IPOPT proves it
    plan = service.plan(dc.replace(base_input, tf_max_s=1.5))
    assert plan.status is PlanStatus.INFEASIBLE
    assert "Infeasible" in plan.status_text
    assert plan.diagnosis and "Infeasible" in plan.diagnosis[0]
    # then the most violated constraints at IPOPT's last point, by name, node and amount
    assert len(plan.diagnosis) > 1 and all(" at node " in d and "violated by" in d for d in plan.diagnosis[1:])


@pytest.mark.slow
def test_trapezoidal_and_chebyshev_agree(service, base_input, sc_plan) -> None:
    # The same t_f and momentum distribution. Not the same arm configuration: two local optima
    # of nearly equal cost end at joints (5, -59, 24, 15) and (-21, 17, -60, 49) deg, and which
    # one a transcription finds flips with small changes (the nozzle, the node count; measured).
    trap = PlanningService(service.chaser, PlannerSettings(method="trapezoidal", nodes=60, step1_nodes=20))
    plan = trap.plan(base_input)
    # the solver converged; verification may refuse the second-order solution at contact
    assert plan.solve.step2_status == "Solve_Succeeded", plan.status_text
    assert plan.tf == pytest.approx(sc_plan.tf, rel=0.02)
    np.testing.assert_allclose(plan.momentum.L_bm[-1], sc_plan.momentum.L_bm[-1], atol=1.0)
    # second order vs spectral: the trapezoidal re-simulation misses by millimetres
    assert plan.final_errors.position_m > sc_plan.final_errors.position_m


@pytest.mark.slow
def test_sample_period_sets_the_plan_file_spacing(service, base_input) -> None:
    # uniform, at most the requested period apart: that period, or the service halved it
    # until the file replayed (measured: the S/C plan needs 2.5 ms to stay within 1 mm)
    plan = service.plan(dc.replace(base_input, sample_period_s=0.005))
    assert plan.solved
    assert plan.requested_sample_period_s == 0.005
    spacing = np.diff(plan.t)
    np.testing.assert_allclose(spacing, plan.sample_period_s, rtol=1e-9)
    halvings = np.log2(0.005 / plan.sample_period_s)
    assert halvings >= -1e-9 and len(plan.t) == int(np.ceil(plan.tf / (0.005 / 2 ** round(halvings)) - 1e-9)) + 1
    assert plan.verification.check("file replay path").passed


def test_plan_file_contract(sc_plan, tmp_path: Path) -> None:
    from ff_planner.plan import read_plan, write_plan

    data = read_plan(write_plan(sc_plan, tmp_path / "plan.json"))
    n = len(data["t"])
    assert n >= 200 and data["t"][0] == 0.0 and data["t"][-1] == pytest.approx(sc_plan.tf)
    assert np.all(np.diff(data["t"]) > 0)
    for key in ("q_arm", "v_arm", "tau"):
        assert np.shape(data[key]) == (n, 4)
    for key in ("base_position", "base_linear_velocity", "base_angular_velocity"):
        assert np.shape(data[key]) == (n, 3)
    assert np.shape(data["base_orientation"]) == (n, 4)
    for key in ("L_b", "L_bm", "L_p"):
        assert np.shape(data["momentum"][key]) == (n, 3)
    assert len(data["momentum"]["L_t"]) == 3
    assert data["root_joint"] == "planar" and data["grasp_frame"] == "grasp_tool"
    assert data["joint_names"] == ["joint_1", "joint_2", "joint_3", "joint_4"]
    assert data["urdf"] == "config/urdf/chaser_planar.urdf"
    for key in ("mass", "inertia", "com_position", "orientation", "angular_velocity", "grasp_point_body", "grasp_position_tf", "grasp_velocity_tf"):
        assert key in data["target"]
    assert set(data["final_errors"]) >= {"position_m", "velocity_mps"}
    assert set(data["solve"]) >= {"method", "nodes", "step1_s", "step2_s", "total_s", "iterations"}
    # provenance: the first t_f guess (the bounds' geometric mean) and the solver options
    assert data["solve"]["tf_guesses"][0] == pytest.approx(60.0**0.5, rel=1e-12)
    assert data["solve"]["control_smoothing"] == 0.0 and data["solve"]["clearance_hessian"] == "exact"
    from ff_planner.plan import SolveStats

    assert SolveStats.from_dict(data["solve"]) == sc_plan.solve
    older = {k: v for k, v in data["solve"].items() if k not in ("tf_guesses", "control_smoothing", "clearance_hessian")}
    assert SolveStats.from_dict(older).tf_guesses == () and SolveStats.from_dict(older).clearance_hessian == "exact"
    assert set(data["delta_v"]) >= {"method_mps", "sync_mps"}
    # momentum split sums to the conserved total at every sample
    L = np.asarray(data["momentum"]["L_b"]) + np.asarray(data["momentum"]["L_bm"]) + np.asarray(data["momentum"]["L_p"])
    np.testing.assert_allclose(L, -np.asarray(data["momentum"]["L_t"])[None, :].repeat(n, 0), atol=1e-6)


def test_cli_plan_writes_plan_and_plot_and_exit_3_when_infeasible(tmp_path: Path) -> None:
    import yaml

    exe = Path(sys.prefix) / "bin" / "ff-planner"
    data = yaml.safe_load((SCENARIOS / "paper_sc_target.yaml").read_text())
    data["target"]["com_position"] = [0.3, 12.0, 0.0]
    far = tmp_path / "far.yaml"
    far.write_text(yaml.safe_dump(data))
    out = tmp_path / "far.json"
    fig = tmp_path / "far.png"
    proc = subprocess.run(
        [str(exe), "plan", "--scenario", str(far), "--output", str(out), "--plot", str(fig), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 3, proc.stderr
    assert json.loads(out.read_text())["status"] == "infeasible"
    assert fig.stat().st_size > 10_000
    # the last line breaks the wall time down; refused by the prechecks, no NLP was built
    assert re.search(r"wall time\s+: \d+\.\d s so far = start-up \d+\.\d \+ model \d+\.\d \+ NLPs 0\.0 \+ solve 0\.0", proc.stdout), proc.stdout


def test_time_limit_gives_timeout(service, base_input) -> None:
    plan = service.plan(base_input, time_limit_s=0.0)
    assert plan.status is PlanStatus.TIMEOUT and "time limit" in plan.status_text


@pytest.mark.slow
def test_3d_chaser_with_a_free_flyer_root_plans_and_verifies() -> None:
    # The slowest test (about 2-3 min with an empty NLP cache: the 3D NLPs take about 1.5 min to build),
    # and the only end-to-end check of the free-flyer path (it caught a missing zero-gravity).
    sc3 = load_scenario(SCENARIOS / "sc_target_3d.yaml")
    chaser = load_chaser(sc3.chaser.urdf, sc3.chaser.root_joint, sc3.chaser.grasp_frame)
    service = PlanningService(chaser, PlannerSettings(nodes=sc3.problem.nodes, step1_nodes=sc3.problem.step1_nodes))
    plan = service.plan(request_from_scenario(sc3, chaser))
    _assert_verified(plan)
    assert plan.summary.eq6_satisfied
    assert np.shape(plan.q_arm)[1] == 6 and np.shape(plan.base_orientation)[1] == 4
    np.testing.assert_allclose(np.linalg.norm(plan.base_orientation, axis=1), 1.0, atol=1e-9)
    # issue #12: the spin axis 30 deg out of the plane, met in SE(3), on the same NLPs (the
    # full grasp's rows are freed by their bounds for the axis grasp above)
    tilted = load_scenario(SCENARIOS / "sc_tilted_spin_3d.yaml")
    plan = service.plan(request_from_scenario(tilted, chaser))
    _assert_verified(plan)
    assert plan.summary.eq6_satisfied
    roll, rate = plan.verification.check("tool roll"), plan.verification.check("angular rate")
    assert roll.passed and roll.value < 0.5 and "all three" in rate.detail
    # the plan file's replay is held to the same SE(3) contact
    assert plan.verification.check("file replay tool roll").passed and "all three" in plan.verification.check("file replay angular rate").detail
    assert abs(plan.target.grasp(plan.tf)[1][2]) > 0.05  # the feature moves along z at contact
    # issue #12: the Vega body nutating (axisymmetric closed form), its nozzle met axis-only
    # (the roll about it is free); step 1 from the reaching guess (it was infeasible from
    # coasting with the quaternion state)
    vega = load_scenario(SCENARIOS / "vega_nutating_3d.yaml")
    plan = service.plan(request_from_scenario(vega, chaser))
    _assert_verified(plan)
    assert plan.summary.eq6_satisfied
    assert abs(plan.target.grasp(plan.tf)[1][2]) > 0.04  # the nozzle moves 4.6 cm/s along z at contact
    with pytest.raises(KeyError):
        plan.verification.check("tool roll")  # axis-only: the roll is not checked
    with pytest.raises(KeyError):
        plan.verification.check("file replay tool roll")
