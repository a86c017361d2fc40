"""The measured chaser: momentum about the origin, the base velocity that keeps it, the
propagation to a plan's start, the checks at the door, and a plan from a measured state."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.chaser_state import ChaserState, base_velocity_for, held_rates, momentum_of, propagate, rewind
from ff_planner.errors import RequestError
from ff_planner.latency import LatencyAllowance
from ff_planner.momentum import momentum_split, preload_base_velocity
from ff_planner.paths import config_dir
from ff_planner.sampling import sample_count, sample_solution, solution_torque
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.verify import verify_plan


def _random_state(chaser, seed: int) -> ChaserState:
    rng = np.random.default_rng(seed)
    q = pin.randomConfiguration(chaser.model, -np.ones(chaser.model.nq), np.ones(chaser.model.nq))
    return ChaserState.checked(chaser, 0.0, q, rng.normal(size=chaser.model.nv) * 0.1)


def test_the_momentum_is_pinocchios_about_the_origin(chaser) -> None:
    for seed in range(5):
        s = _random_state(chaser, seed)
        split = momentum_split(chaser, s.q, s.v)
        np.testing.assert_allclose(momentum_of(chaser, s.q, s.v), np.concatenate([split.P, split.L]), atol=1e-10)


def test_the_base_velocity_for_a_momentum_gives_that_momentum_back(chaser) -> None:
    s = _random_state(chaser, 7)
    h = s.momentum(chaser)
    nb = chaser.nv_base
    v = base_velocity_for(chaser, s.q, s.v[nb:], h)
    np.testing.assert_allclose(v, s.v, atol=1e-10)
    other = base_velocity_for(chaser, s.q, s.v[nb:] + 0.05, h)
    rows = chaser.momentum_rows
    np.testing.assert_allclose(momentum_of(chaser, s.q, other)[rows], h[rows], atol=1e-10)
    assert np.abs(other[:nb] - s.v[:nb]).max() > 1e-4  # the base takes up the arm's change


def test_a_planar_chaser_with_its_arm_at_rest_moves_as_one_rigid_body(chaser) -> None:
    # the closed form (propagate, arm at rest) against the RK4 march (the same arm motion
    # given explicitly, 2 ms steps): the same state after 23 s to 1e-9, with and without a
    # drift of the centre of mass; the momentum is kept (on the rows a planar base moves in). A free flyer is still marched (a
    # torque-free rigid body tumbles: no closed form): the same bits as the explicit march.
    s = _random_state(chaser, 5)
    nb = chaser.nv_base
    if not chaser.planar:
        rest = ChaserState.checked(chaser, 0.0, s.q, np.concatenate([s.v[:nb], np.zeros(chaser.model.nv - nb)]))
        marched = propagate(chaser, rest, 3.0, arm=held_rates(rest.q[chaser.nq_base :], rest.v[nb:]))
        np.testing.assert_array_equal(propagate(chaser, rest, 3.0).q, marched.q)
        return
    for drift in (np.zeros(nb), np.array([0.01, -0.02, 0.0])):
        v = np.concatenate([s.v[:nb] + drift, np.zeros(chaser.model.nv - nb)])
        rest = ChaserState.checked(chaser, 0.0, s.q, v)
        closed = propagate(chaser, rest, 23.0)
        marched = propagate(chaser, rest, 23.0, arm=held_rates(rest.q[chaser.nq_base :], rest.v[nb:]), max_step_s=0.002)
        np.testing.assert_allclose(closed.q, marched.q, atol=1e-9)
        np.testing.assert_allclose(closed.v, marched.v, atol=1e-9)
        rows = chaser.momentum_rows  # P_x, P_y, L_z: the planar joint holds the others
        np.testing.assert_allclose(closed.momentum(chaser)[rows], rest.momentum(chaser)[rows], atol=1e-9)
        assert closed.stamp_s == 23.0
        assert np.abs(closed.q[:2] - rest.q[:2]).max() > 1e-3  # it did move


def test_propagation_keeps_the_momentum_and_moves_the_arm_as_told(chaser) -> None:
    s = _random_state(chaser, 11)
    later = propagate(chaser, s, 0.73)
    assert later.stamp_s == pytest.approx(0.73)
    rows = chaser.momentum_rows
    np.testing.assert_allclose(later.momentum(chaser)[rows], s.momentum(chaser)[rows], atol=1e-9)
    nq, nb = chaser.nq_base, chaser.nv_base
    np.testing.assert_allclose(later.q[nq:], s.q[nq:] + 0.73 * s.v[nb:], atol=1e-12)
    # two halves land where one whole does (to the integrator's accuracy)
    halves = propagate(chaser, propagate(chaser, s, 0.365), 0.365)
    np.testing.assert_allclose(halves.q, later.q, atol=1e-8)


def test_rewinding_is_propagation_run_backwards(chaser) -> None:
    """``rewind`` (time reversal) is checked against ``propagate`` forward: the rewound state
    propagated by the same time lands on the state it was rewound from; a state with a
    moving base is not its own rewind (the check can fail)."""
    s = _random_state(chaser, 5)
    nb = chaser.nv_base
    held = ChaserState(2.0, s.q, np.concatenate([s.v[:nb], np.zeros(chaser.n_arm)]))  # the arm at rest, base moving
    earlier = rewind(chaser, held, 1.3)
    assert earlier.stamp_s == pytest.approx(0.7)
    assert np.abs(earlier.q - held.q).max() > 1e-3
    again = propagate(chaser, earlier, 1.3)
    np.testing.assert_allclose(again.q, held.q, atol=1e-8)
    np.testing.assert_allclose(again.v, held.v, atol=1e-8)
    rows = chaser.momentum_rows
    np.testing.assert_allclose(earlier.momentum(chaser)[rows], held.momentum(chaser)[rows], atol=1e-9)


def test_latency_allowance_is_a_floor_raised_by_recent_plan_durations() -> None:
    a = LatencyAllowance(3.0, learn=True, margin=1.25, window=3)
    assert a.allowance_s() == 3.0
    for d in (1.0, 2.0, 4.0):
        a.record(d)
    assert a.allowance_s() == pytest.approx(5.0)  # 1.25 x 4
    for d in (1.0, 1.0, 1.0):  # the 4 s plan leaves the window of 3
        a.record(d)
    assert a.allowance_s() == 3.0
    a.record(float("nan"))
    a.record(-2.0)  # a clock that jumped back
    assert a.recent_s == (1.0, 1.0, 1.0)
    a.record(8.0)
    a.configure(3.0, learn=False)
    assert a.allowance_s() == 3.0
    with pytest.raises(RequestError, match="latency allowance"):
        LatencyAllowance(float("inf"))
    with pytest.raises(RequestError, match="margin"):
        LatencyAllowance(1.0, margin=0.5)


def test_latency_allowance_is_capped_and_the_floor_wins_over_the_cap() -> None:
    """Issue #22: the learnt allowance ran away to 78 s; it is capped (the floor still holds)."""
    a = LatencyAllowance(3.0, learn=True, cap_s=10.0)
    a.record(60.0)  # a 60 s plan: 1.25 x 60 = 75 s uncapped
    assert a.allowance_s() == 10.0
    a.configure(3.0, True, cap_s=20.0)
    assert a.allowance_s() == 20.0
    a.configure(30.0, True, cap_s=20.0)  # a floor above the cap is the user's explicit choice
    assert a.allowance_s() == 30.0
    a.configure(3.0, True, cap_s=math.inf)
    assert a.allowance_s() == pytest.approx(75.0)
    with pytest.raises(RequestError, match="cap"):
        LatencyAllowance(1.0, cap_s=-1.0)


def test_a_locked_planar_arm_turns_the_base_at_a_constant_rate(planar_chaser) -> None:
    """Arm at rest: the chaser is one rigid body, its planar twist is constant, so the yaw
    grows linearly and the centre of mass moves on a straight line (an independent check of
    the propagation)."""
    sc = load_scenario(config_dir() / "scenarios" / "paper_sc_target.yaml")
    req = request_from_scenario(sc, planar_chaser)
    v = preload_base_velocity(planar_chaser, req.q0, req.target_motion.angular_momentum())
    v[:2] = [0.01, -0.02]
    s = ChaserState.checked(planar_chaser, 0.0, req.q0, v)
    later = propagate(planar_chaser, s, 4.0, held_rates(req.q0[4:], np.zeros(planar_chaser.n_arm)))
    yaw0, yaw1 = np.arctan2(s.q[3], s.q[2]), np.arctan2(later.q[3], later.q[2])
    assert yaw1 - yaw0 == pytest.approx(4.0 * v[2], abs=1e-9)
    assert later.v[2] == pytest.approx(v[2], abs=1e-12)
    c0, c1 = momentum_split(planar_chaser, s.q, s.v).com, momentum_split(planar_chaser, later.q, later.v).com
    P = momentum_split(planar_chaser, s.q, s.v).P
    np.testing.assert_allclose(c1 - c0, 4.0 * P / planar_chaser.total_mass, atol=1e-9)


@pytest.mark.parametrize(
    ("q", "v", "match"),
    [
        ("short", None, "entries"),
        ("nan", None, "finite"),
        ("unit", None, "unit norm"),
    ],
)
def test_a_bad_chaser_state_is_refused_with_the_reason(chaser, q, v, match) -> None:
    s = _random_state(chaser, 3)
    bad_q = s.q.copy()
    if q == "short":
        bad_q = bad_q[:-1]
    elif q == "nan":
        bad_q[-1] = np.nan
    else:
        bad_q[2 if chaser.planar else 3] *= 1.5
    with pytest.raises(RequestError, match=match):
        ChaserState.checked(chaser, 0.0, bad_q, s.v)


@pytest.fixture(scope="module")
def measured_case(planar_chaser):
    """The paper's S/C case from a measured chaser: the pre-load 3 % short of -L_t, the arm
    moving, the state propagated 0.5 s to the plan's start."""
    sc = load_scenario(config_dir() / "scenarios" / "paper_sc_target.yaml")
    req = request_from_scenario(sc, planar_chaser)
    v = preload_base_velocity(planar_chaser, req.q0, 0.97 * req.target_motion.angular_momentum())
    v[planar_chaser.nv_base :] = [0.01, -0.02, 0.0, 0.01]
    start = propagate(planar_chaser, ChaserState.checked(planar_chaser, 0.0, req.q0, v), 0.5)
    service = PlanningService(planar_chaser, PlannerSettings(step1_nodes=sc.problem.step1_nodes))
    request = dataclasses.replace(req, q0=start.q, v0=start.v)
    return planar_chaser, start, service.plan(request, name="measured"), service, request


@pytest.mark.slow
def test_a_plan_from_a_measured_state_starts_there_and_conserves_its_momentum(measured_case) -> None:
    chaser, start, plan, _, _ = measured_case
    assert plan.solved, plan.status_text
    nq, nb = chaser.nq_base, chaser.nv_base
    np.testing.assert_array_equal(plan.q_arm[0], start.q[nq:])
    np.testing.assert_allclose(plan.v_arm[0], start.v[nb:], atol=1e-12)
    np.testing.assert_allclose(plan.base_position[0, :2], start.q[:2], atol=1e-12)
    np.testing.assert_allclose(plan.base_angular_velocity[0, 2], start.v[2], atol=1e-9)
    h = start.momentum(chaser)
    L = plan.momentum.L_b + plan.momentum.L_bm + plan.momentum.L_p
    np.testing.assert_allclose(L[:, 2], h[5], rtol=1e-6)
    cs = plan.chaser_start
    assert cs is not None and cs.source == "measured"
    np.testing.assert_allclose(cs.momentum, h, atol=1e-9)
    L_t = plan.momentum.L_t
    expected = np.linalg.norm(momentum_split(chaser, start.q, start.v).L + L_t) / np.linalg.norm(L_t)
    assert cs.preload_error_ratio == pytest.approx(expected, rel=1e-9)
    assert 0.02 < cs.preload_error_ratio < 0.05  # the 3 % short pre-load, with the arm's rates
    assert plan.to_dict()["chaser_start"]["source"] == "measured"


@pytest.mark.slow
def test_the_initial_momentum_check_catches_a_plan_that_conserves_the_wrong_momentum(measured_case) -> None:
    chaser, start, plan, service, request = measured_case
    outcome = service.planner.solve(request)
    samples = sample_solution(service.planner.problem, outcome, sample_count(outcome.final.solution.tf, 0.01))
    h = start.momentum(chaser)

    def initial_momentum(**kw):
        v = verify_plan(chaser, outcome.target, start.q, start.v, samples, tau_of_t=solution_torque(outcome), **kw)
        return v.check("initial momentum")

    assert initial_momentum(momentum0=h).passed
    assert not initial_momentum(momentum0=h * 1.05).passed
    assert not initial_momentum().passed  # the Eq. 12 pre-load, which this chaser misses by 3 %


@pytest.mark.slow  # its module fixture takes 14-20 s (make check leaves it out)
def test_the_nlp_bounds_widen_to_a_start_past_the_backed_off_rate_limit(measured_case) -> None:
    """A tracking re-plan can start where the executing plan runs at its rate limit, a hair
    past the 0.5 % back-off (measured: 0.99500011 of the limit): the bounds widen to the start
    (else IPOPT reports the NLP infeasible), and only there."""
    from ff_planner.planner import LIMIT_BACKOFF

    chaser, _, _, service, request = measured_case
    planner = service.planner
    layout = planner.problem.layout
    limits = request.limits(chaser)
    prep = planner.prepare(request)
    x0 = prep.x0.copy()
    normal = planner._bounds(request, x0)
    assert normal.x_upper[layout.arm_v][0] == pytest.approx((1 - LIMIT_BACKOFF) * limits.v_limit[0])
    x0[layout.arm_v.start] = 0.99500011 * limits.v_limit[0]
    widened = planner._bounds(request, x0)
    assert widened.x_upper[layout.arm_v][0] == x0[layout.arm_v.start]
    np.testing.assert_array_equal(widened.x_upper[layout.arm_v][1:], normal.x_upper[layout.arm_v][1:])
    assert np.all(widened.x_lower <= x0) and np.all(x0 <= widened.x_upper)
