"""The capture NLP row by row: clearance rows (pairs and smooth minimum), the Gauss-Newton and
objective-only Hessians, the torque-rate penalty, solver options."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest
from capture_cases import SCENARIOS, _assert_verified

from ff_planner.model import load_chaser
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.transcription import get_transcription


def test_nlp_keeps_every_body_but_the_gripper_off_the_grasp_feature(planner, base_input) -> None:
    """The feature's clearance rows: a sphere of link_2 on the feature's axis gives -1 (gap 0),
    one 1 m off it a positive row; the gripper's spheres have no row; radius 0 turns the rows
    off (= 1)."""

    import pinocchio as pin

    from ff_planner.ocp.problem import TargetParameters
    from ff_planner.target import TargetMotion

    problem, chaser = planner.problem, planner.chaser
    names = problem.clearance_names
    rows = [k for k, n in enumerate(names) if n.endswith("/ grasp feature")]
    assert rows and not any(n.startswith(("link_4 /", "grasp_tool /")) for n in (names[k] for k in rows))
    k = next(k for k in rows if names[k].startswith("link_2 /"))
    # put the grasp point on the first link_2 sphere's centre, feature axis along +y world
    cm = problem.collision
    i = next(j for j, sp in enumerate(cm.spheres) if sp.body == "link_2")
    m, d = chaser.model, chaser.model.createData()
    pin.forwardKinematics(m, d, base_input.q0)
    centre = d.oMi[cm.spheres[i].joint].act(cm.spheres[i].center)
    layout = problem.layout
    ref = layout.reference_of(base_input.q0)
    x = np.concatenate([layout.s_of_q(base_input.q0, ref), np.zeros(layout.nu)])
    body = base_input.target_body  # grasp point (0, -1.6, 0), axis +y body: the feature runs +y from it

    def row(offset: np.ndarray, radius: float) -> float:
        b = dc.replace(body, feature_radius=radius)
        com = centre + offset + np.array([0.0, 1.6, 0.0])
        st = dc.replace(base_input.target_state, t=0.0, com_position=com, orientation=np.array([0.0, 0.0, 0.0, 1.0]))
        motion = TargetMotion(b, st)
        p = TargetParameters.of(motion, ref_at_tf=False, h0=np.zeros(layout.n_momentum), window_s=5.0, base_reference=ref).pack()
        return float(problem.clearance(x, 0.0, 5.0, p, 0.05).full().ravel()[k])

    assert row(np.zeros(3), 0.05) == pytest.approx(-1.0, abs=1e-4)  # the smooth clamp rounds the end by 1 mm
    assert row(np.array([1.0, 0.8, 0.0]), 0.05) > 0.0
    assert row(np.zeros(3), 0.0) == pytest.approx(1.0)


def test_gauss_newton_hessian_leaves_out_exactly_the_clearance_rows(planner, base_input) -> None:
    from ff_planner.ocp.nlp import TranscribedNLP

    tr = get_transcription("trapezoidal", 6)
    exact = TranscribedNLP(planner.problem, tr, "min_torque", tol=1e-4, max_iter=10)
    gn = TranscribedNLP(planner.problem, tr, "min_torque", tol=1e-4, max_iter=10, clearance_hessian="gauss_newton")
    hess_exact = exact.solver.get_function("nlp_hess_l")
    hess_gn = gn.solver.get_function("nlp_hess_l")
    rng = np.random.default_rng(3)
    w = rng.normal(size=hess_exact.size1_in(0)) * 0.3
    # the parameters of a real target (random ones make a shape with negative semi-axes, or a
    # Chebyshev window of zero length, where the rows are NaN), the weights and the margin
    p = np.concatenate([planner.prepare(base_input).p_target, [1.0, 1.0, 1.0], [0.05]])
    assert p.size == hess_exact.size1_in(1)
    clear = exact._slices["clearance"]
    only_clear = np.zeros(exact.ng)
    only_clear[clear] = rng.uniform(0.5, 1.0, clear.stop - clear.start)
    rest = rng.uniform(-1, 1, exact.ng)
    rest[clear] = 0.0

    def h(fun, lam_f: float, lam_g: np.ndarray) -> np.ndarray:
        return np.asarray(fun(w, p, lam_f, lam_g).full())

    # the clearance rows' curvature is there in the exact Hessian and gone in Gauss-Newton's ...
    assert np.abs(h(hess_exact, 0.0, only_clear)).max() > 1e-3
    assert np.abs(h(hess_gn, 0.0, only_clear)).max() == 0.0
    # ... and everything else is the same
    np.testing.assert_allclose(h(hess_gn, 0.7, rest), h(hess_exact, 0.7, rest), rtol=1e-9, atol=1e-9)


def test_objective_hessian_is_the_objectives_alone(planner, base_input) -> None:
    """clearance_hessian "objective": lam_f grad^2 f, whatever the rows' multipliers; the exact
    Hessian with the same lam_f and no row multiplier is the same matrix."""
    from ff_planner.ocp.nlp import TranscribedNLP

    tr = get_transcription("trapezoidal", 6)
    exact = TranscribedNLP(planner.problem, tr, "bolza", tol=1e-4, max_iter=10)
    obj = TranscribedNLP(planner.problem, tr, "bolza", tol=1e-4, max_iter=10, clearance_hessian="objective")
    hess_exact = exact.solver.get_function("nlp_hess_l")
    hess_obj = obj.solver.get_function("nlp_hess_l")
    rng = np.random.default_rng(4)
    w = rng.normal(size=hess_exact.size1_in(0)) * 0.3
    w[-1] = 6.0  # t_f
    p = np.concatenate([planner.prepare(base_input).p_target, [1.0, 0.02, 0.001], [0.05]])
    lam_g = rng.uniform(-1, 1, exact.ng)

    def h(fun, lam_f: float, lam: np.ndarray) -> np.ndarray:
        return np.asarray(fun(w, p, lam_f, lam).full())

    assert np.abs(h(hess_exact, 0.0, lam_g)).max() > 1e-3  # the rows have curvature ...
    assert np.abs(h(hess_obj, 0.0, lam_g)).max() == 0.0  # ... which "objective" leaves out
    np.testing.assert_allclose(h(hess_obj, 0.7, lam_g), h(hess_exact, 0.7, np.zeros(exact.ng)), rtol=1e-9, atol=1e-9)
    assert np.abs(h(hess_obj, 0.7, lam_g)).max() > 0.0


def test_smoothing_penalty_is_eps_times_the_integral_of_the_squared_torque_rate(planner) -> None:
    from ff_planner.ocp.nlp import TranscribedNLP

    tr = get_transcription("trapezoidal", 5)
    plain = TranscribedNLP(planner.problem, tr, "bolza", tol=1e-6, max_iter=10)
    eps = 0.25
    smooth = TranscribedNLP(planner.problem, tr, "bolza", tol=1e-6, max_iter=10, smoothing=eps)
    f0 = plain.solver.get_function("nlp_f")
    f1 = smooth.solver.get_function("nlp_f")
    nx, nu, N = plain.nx, plain.nu, plain.N
    rng = np.random.default_rng(5)
    X = rng.normal(size=(nx, N)) * 0.1
    tf = 4.0
    t = tr.tau * tf
    U = np.vstack([np.full(N, 2.0) * t + 1.0 * j for j in range(nu)])  # du/dt = 2 N m/s in each joint
    w = plain.decision_vector(X, U, tf)
    p = rng.normal(size=f0.size1_in(1))
    extra = float(f1(w, p)[0]) - float(f0(w, p)[0])
    assert extra == pytest.approx(eps * nu * 2.0**2 * tf, rel=1e-9)


@pytest.mark.slow
def test_hp_radau_with_the_torque_rate_penalty_verifies_at_the_strict_tolerances(sc) -> None:
    # hp_radau with the torque-rate penalty (1e-5) and the Gauss-Newton clearance Hessian, through
    # the service's refinement (31 nodes miss by 3.9 mm; measured: verified at 60 nodes)
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    settings = PlannerSettings(method="hp_radau", nodes=31, step1_nodes=20, control_smoothing=1e-5, clearance_hessian="gauss_newton")
    service = PlanningService(chaser, settings)
    plan = service.plan(request_from_scenario(sc, chaser))
    _assert_verified(plan)
    assert plan.summary.L_b_tf_ratio < 0.01  # the ideal distribution, as with the paper's method
    assert plan.solve.nodes <= 60 and all(n < plan.solve.nodes for n in plan.solve.refinements)


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [
        ("control_smoothing", -1e-3, "finite number >= 0"),
        ("control_smoothing", float("nan"), "finite"),
        ("clearance_hessian", "bfgs", "one of"),
        ("clearance_rows", "closest", "one of"),
    ],
)
def test_bad_solver_options_are_refused(field: str, value: object, reason: str) -> None:
    from ff_planner.errors import UsageError

    with pytest.raises(UsageError, match=reason):
        PlannerSettings(**{field: value})


def test_smooth_min_is_a_lower_bound_of_the_minimum_within_ln_n_over_beta() -> None:
    import casadi as ca

    from ff_planner.errors import ModelError
    from ff_planner.ocp.collision import smooth_min

    beta = 100.0
    g = ca.SX.sym("g", 85)
    ks = ca.Function("ks", [g], [smooth_min(g, beta)])
    rng = np.random.default_rng(11)
    for spread in (1e-3, 0.1, 10.0, 1e3):  # near-equal rows ... rows far apart, and extreme values
        values = rng.normal(size=85) * spread
        got = float(ks(values))
        assert np.isfinite(got)
        assert values.min() - np.log(85) / beta - 1e-12 <= got <= values.min() + 1e-12
    equal = np.full(85, 0.3)  # the worst case: every row equally close
    assert float(ks(equal)) == pytest.approx(0.3 - np.log(85) / beta, rel=1e-12)
    one_close = np.concatenate([[0.01], np.full(84, 5.0)])  # one pair much closer: ~exact
    assert float(ks(one_close)) == pytest.approx(0.01, abs=1e-12)
    with pytest.raises(ModelError, match="sharpness"):
        smooth_min(g, 0.0)


def test_clearance_min_is_negative_exactly_where_a_pair_row_is(planner, base_input) -> None:
    problem = planner.problem
    rng = np.random.default_rng(12)
    p = planner.prepare(base_input).p_target
    seen_negative = seen_positive = False
    for _ in range(40):
        x = rng.normal(size=problem.layout.nx) * 1.5  # base poses and arm angles all over the place
        rows = problem.clearance(x, 0.0, 5.0, p, 0.05).full().ravel()
        smin = float(problem.clearance_min(x, 0.0, 5.0, p, 0.05))
        assert smin <= rows.min() + 1e-12
        assert smin >= rows.min() - np.log(rows.size) / 100.0 - 1e-12
        seen_negative |= rows.min() < 0
        seen_positive |= smin > 0
    assert seen_negative and seen_positive  # both sides were exercised


def test_smooth_min_rows_replace_the_pair_rows_one_per_node(planner, base_input) -> None:
    from ff_planner.ocp.nlp import TranscribedNLP

    tr = get_transcription("trapezoidal", 6)
    pairs = TranscribedNLP(planner.problem, tr, "min_torque", tol=1e-4, max_iter=10)
    smin = TranscribedNLP(planner.problem, tr, "min_torque", tol=1e-4, max_iter=10, clearance_rows="smooth_min")
    n_pairs = planner.problem.n_clearances
    assert pairs.ng - smin.ng == 6 * (n_pairs - 1)
    sl = smin._slices["clearance"]
    assert sl.stop - sl.start == 6
    g = np.zeros(smin.ng)
    lbg, ubg = smin.bounds_arrays(planner.prepare(base_input).bounds)[2:]
    g[sl.start + 2] = -0.5
    assert any("clearance at node 2 (smooth minimum" in v for v in smin.most_violated(g, lbg, ubg))


@pytest.mark.slow
def test_smooth_min_clearance_plans_verify_on_the_vega_case() -> None:
    # the fast configuration: hp_radau at 60 nodes, torque-rate penalty, Gauss-Newton clearance
    # Hessian, one smooth-minimum clearance row per node (measured: verified to 0.3 mm)
    sc = load_scenario(SCENARIOS / "paper_vega_rb.yaml")
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    settings = PlannerSettings(
        method="hp_radau", nodes=60, step1_nodes=20, control_smoothing=1e-5, clearance_hessian="gauss_newton", clearance_rows="smooth_min"
    )
    plan = PlanningService(chaser, settings).plan(request_from_scenario(sc, chaser))
    _assert_verified(plan)
    assert plan.solve.clearance_rows == "smooth_min" and plan.solve.nodes == 60
    assert plan.verification.check("clearance").value >= sc.problem.collision_margin_m
