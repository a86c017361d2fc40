"""The multiple-shooting candidate core (ff_planner.ocp.shooting, issue #23's study).

Checked against independent computations: the RK4 stage against numeric Pinocchio (ABA on
the configuration manifold, fine steps), the torque integral against a fine quadrature of
the piecewise-linear torque, and a solved step 2 against a 1 ms replay of its torques.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.errors import RequestError
from ff_planner.model import load_chaser
from ff_planner.ocp.compiled import compiled_stage
from ff_planner.ocp.shooting import ShootingNLP, rk4_stage
from ff_planner.ocp.stagewise import StagewiseNLP
from ff_planner.paths import config_dir
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService

SCENARIO = config_dir() / "scenarios" / "paper_sc_target.yaml"
PAPER_TF_S = 7.199


@pytest.fixture(scope="module")
def service() -> PlanningService:
    sc = load_scenario(SCENARIO)
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    svc = PlanningService(chaser, PlannerSettings(nodes=30, step1_nodes=20))
    svc.warm_up()
    return svc


@pytest.fixture(scope="module")
def request_(service):
    return request_from_scenario(load_scenario(SCENARIO), service.chaser)


@pytest.fixture(scope="module")
def prep(service, request_):
    return service.planner.prepare(request_)


def _fine_motion(service, prep, torque, duration: float, step: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) after ``duration`` of numeric Pinocchio from the prepared start, RK4 at ``step``."""
    problem, chaser = service.planner.problem, service.chaser
    model, data = chaser.model, chaser.model.createData()
    x0 = prep.x0
    q = np.asarray(problem.configuration(x0, prep.p_target).full()).ravel()
    v = np.asarray(problem.velocity(x0, prep.p_target).full()).ravel()
    nb = chaser.nv_base

    def acc(qq, vv, t):
        return pin.aba(model, data, qq, vv, np.concatenate([np.zeros(nb), torque(t)]))

    n = int(math.ceil(duration / step))
    h, t = duration / n, 0.0
    for _ in range(n):
        a1 = acc(q, v, t)
        v2 = v + a1 * h / 2
        a2 = acc(pin.integrate(model, q, v * h / 2), v2, t + h / 2)
        v3 = v + a2 * h / 2
        a3 = acc(pin.integrate(model, q, v2 * h / 2), v3, t + h / 2)
        v4 = v + a3 * h
        a4 = acc(pin.integrate(model, q, v3 * h), v4, t + h)
        q = pin.integrate(model, q, h / 6 * (v + 2 * v2 + 2 * v3 + v4))
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        t += h
    return q, v


def _assert_replay_reaches_the_grasp(service, prep, torque, tf: float) -> np.ndarray:
    """Replay ``torque`` at 1 ms by numeric Pinocchio: the grasp frame within 1 mm of the grasp
    point and 1 mm/s of its velocity at t_f (the plane's two axes); returns q(t_f)."""
    q, v = _fine_motion(service, prep, torque, tf, step=1e-3)
    chaser, problem = service.chaser, service.planner.problem
    model, data = chaser.model, chaser.model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    fid = chaser.grasp_frame_id()
    g_pos, g_vel, _a, _w = (np.asarray(z.full()).ravel() for z in problem.target_grasp(tf, tf, prep.p_target))
    assert np.linalg.norm((data.oMf[fid].translation - g_pos)[:2]) <= 1e-3
    tool_v = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    assert np.linalg.norm((tool_v - g_vel)[:2]) <= 1e-3
    return q


@pytest.mark.slow
def test_rk4_stage_is_the_free_floating_motion_under_a_linear_torque(service, prep) -> None:
    """One 0.2 s stage, the torque linear from u0 to u1, against numeric Pinocchio at 0.1 ms
    steps: with 32 RK4 steps the arm's angles agree to 1e-8 rad and its rates to 1e-7 rad/s
    (measured 3.6e-9 and 4.9e-8), and the error falls as RK4's, h^4: 8 steps are ~256 times
    worse (measured 8.7e-7 rad)."""
    problem = service.planner.problem
    layout = problem.layout
    u0, u1, h = np.array([4.0, -3.0, 2.0, -1.0]), np.array([-2.0, 3.0, -4.0, 1.5]), 0.2
    q, v = _fine_motion(service, prep, lambda t: u0 + (u1 - u0) * t / h, h)
    nb, nqb = service.chaser.nv_base, service.chaser.nq_base

    def errors(substeps: int, u_end: np.ndarray = u1) -> tuple[float, float]:
        x1 = np.asarray(rk4_stage(problem, substeps)(prep.x0, u0, u_end, h, prep.p_target).full()).ravel()
        return float(np.max(np.abs(x1[layout.arm_s] - q[nqb:]))), float(np.max(np.abs(x1[layout.arm_v] - v[nb:])))

    fine_angle, fine_rate = errors(32)
    assert fine_angle <= 1e-8 and fine_rate <= 1e-7
    coarse_angle, _ = errors(8)
    assert 100.0 <= coarse_angle / fine_angle <= 400.0
    # a constant torque (u1 = u0) gives another motion: the stage does use u1
    assert errors(32, u0)[1] > 1e-3


def test_min_torque_cost_is_the_integral_of_the_piecewise_linear_torque(service) -> None:
    nlp = ShootingNLP(service.planner.problem, "min_torque", intervals=4, substeps=1, hessian="objective", max_iter=5)
    rng = np.random.default_rng(7)
    X = rng.normal(size=(nlp.nx, nlp.N))
    U = rng.normal(size=(nlp.nu, nlp.N)) * 3.0
    tf = 6.0
    f = nlp.solver.get_function("nlp_f")
    params = np.zeros(f.size1_in(1))
    value = float(f(nlp.decision_vector(X, U, tf), params))
    t = np.linspace(0.0, tf, 40001)
    u = nlp.torque(U, tf, t)
    assert value == pytest.approx(np.trapezoid(np.sum(u * u, axis=0), t), rel=1e-7)


def test_shooting_refuses_bad_options(service) -> None:
    problem = service.planner.problem
    with pytest.raises(RequestError, match="objective"):
        ShootingNLP(problem, "fastest")  # type: ignore[arg-type]
    with pytest.raises(RequestError, match="hessian"):
        ShootingNLP(problem, "bolza", hessian="bfgs")
    with pytest.raises(RequestError, match="intervals"):
        ShootingNLP(problem, "bolza", intervals=1)


@pytest.mark.slow
def test_step2_by_shooting_from_the_papers_step1_replays_onto_the_grasp(service, request_, prep) -> None:
    """The paper's trapezoidal step 1, then a shooting step 2 (20 intervals x 4 RK4 steps, the
    objective's Hessian): converged, t_f within 2 % of the paper's optimum, and the torques
    replayed at 1 ms by numeric Pinocchio reach the grasp point within 1 mm (measured 0.15 mm)
    and its velocity within 1 mm/s; the last knot's arm angles are the replay's within 1e-3 rad
    (measured 6.4e-4: RK4's error at the NLP's 90 ms steps)."""
    planner = service.planner
    nlp1 = planner.nlp(planner.settings.step1_key)
    tf0 = 7.746
    X1 = planner.coasting_guess(prep.x0, prep.p_target, nlp1.transcription.tau, tf0)
    args = (prep.bounds, prep.p_target, prep.kappa, prep.margin)
    s1 = nlp1.solve(*args, X1, np.zeros((4, nlp1.N)), tf0)
    assert s1.success, s1.status
    sh = ShootingNLP(planner.problem, "bolza", intervals=20, substeps=4, hessian="objective", clearance_rows="pairs")
    X2 = s1.X @ nlp1.transcription.interpolation_matrix(sh.tau).T
    U2 = s1.U @ nlp1.transcription.control_interpolation_matrix(sh.tau).T
    s2 = sh.solve(*args, X2, U2, s1.tf)
    assert s2.success, s2.status
    assert s2.tf == pytest.approx(PAPER_TF_S, rel=0.02)
    split = sh.time_split()
    assert split["nlp_hess_l"] >= 0.0 and split["ipopt"] >= 0.0
    q = _assert_replay_reaches_the_grasp(service, prep, lambda t: sh.torque(s2.U, s2.tf, np.array([t]))[:, 0], s2.tf)
    np.testing.assert_allclose(s2.X[planner.problem.layout.arm_s, -1], q[service.chaser.nq_base :], atol=1e-3)


# -- the stage-wise form (ff_planner.ocp.stagewise) and the compiled stage (ff_planner.ocp.compiled)


@pytest.fixture(scope="module")
def stagewise(service) -> StagewiseNLP:
    """Step 2 in stage-wise form, SQP with HPIPM, the symbolic stage (no compiler needed)."""
    return StagewiseNLP(service.planner.problem, "bolza", intervals=20, substeps=4, solver="sqp_hpipm", clearance_rows="smooth_min")


@pytest.mark.slow
def test_stagewise_gaps_vanish_on_a_propagated_trajectory_and_only_there(service, prep, stagewise) -> None:
    """Knots made by propagating the RK4 stage from x0 under piecewise-linear torques satisfy
    every gap row (to 1e-12) and unpack to what was packed; moving one interior torque knot
    opens the gaps of the two stages beside it and no other."""
    sw, problem = stagewise, service.planner.problem
    rng = np.random.default_rng(3)
    U = rng.normal(size=(sw.nu, sw.N)) * 2.0
    tf, N = 7.0, sw.intervals
    stage = rk4_stage(problem, 4)
    X = np.zeros((sw.nx, sw.N))
    X[:, 0] = prep.x0
    for k in range(N):
        X[:, k + 1] = np.asarray(stage(X[:, k], U[:, k], U[:, k + 1], tf / N, prep.p_target).full()).ravel()
    params = np.concatenate([prep.p_target, prep.kappa, [prep.margin]])
    w = sw.decision_vector(X, U, tf)
    X2, U2, tf2 = sw.unpack(w)
    np.testing.assert_array_equal(X2, X)
    np.testing.assert_array_equal(U2, U)
    assert tf2 == tf

    def gaps(w: np.ndarray) -> np.ndarray:
        g = np.asarray(sw.rows(w, params).full()).ravel()
        out, off = [], 0
        for k in range(N + 1):
            if k < N:
                out.append(np.max(np.abs(g[off : off + sw.nz])))
                off += sw.nz
            off += sw.ng_stage[k]
        return np.array(out)

    assert np.max(gaps(w)) <= 1e-12
    U3 = U.copy()
    U3[:, 7] += 1.0  # u_7 is stage 6's control c_6 and part of stage 7's state z_7
    opened = gaps(sw.decision_vector(X, U3, tf))
    assert set(np.flatnonzero(opened > 1e-6)) == {6, 7}
    lbw, ubw, lbg, ubg = sw.bounds_arrays(prep.bounds)
    assert lbw.size == ubw.size == sw.nw and lbg.size == ubg.size == sw.ng


@pytest.mark.slow  # its module fixture takes 14-20 s (make check leaves it out)
def test_stagewise_hessian_is_gauss_newton_psd_and_block_diagonal(prep, stagewise) -> None:
    """The objective's generalized Gauss-Newton Hessian at a random point: symmetric, no
    eigenvalue below -1e-9 of its largest, and zero between different stages (HPIPM's form)."""
    sw = stagewise
    rng = np.random.default_rng(5)
    w = rng.normal(size=sw.nw)
    w[sw.nz - 1] = 6.0  # T > 0 in every stage
    X, U, _ = sw.unpack(w)
    w = sw.decision_vector(X, U, 6.0)
    params = np.concatenate([prep.p_target, prep.kappa, [prep.margin]])
    H = np.asarray(sw.gauss_newton(w, params).full())
    np.testing.assert_allclose(H, H.T, atol=1e-12)
    eig = np.linalg.eigvalsh(H)
    assert eig.min() >= -1e-9 * eig.max()
    sizes = [sw.nz + (sw.nu if k < sw.intervals else 0) for k in range(sw.N)]
    edges = np.cumsum([0, *sizes])
    for a in range(sw.N):
        for b in range(sw.N):
            if a != b:
                assert not np.any(H[edges[a] : edges[a + 1], edges[b] : edges[b + 1]])


def test_stagewise_refuses_bad_options(service) -> None:
    problem = service.planner.problem
    with pytest.raises(RequestError, match="solver"):
        StagewiseNLP(problem, "bolza", solver="snopt")
    with pytest.raises(RequestError, match="objective"):
        StagewiseNLP(problem, "fastest")  # type: ignore[arg-type]
    with pytest.raises(RequestError, match="intervals"):
        StagewiseNLP(problem, "bolza", intervals=1)


@pytest.mark.slow  # its module fixture takes 14-20 s (make check leaves it out)
def test_step2_by_stagewise_sqp_converges_to_the_shooting_optimum_and_replays(service, prep, stagewise) -> None:
    """The paper's trapezoidal step 1, then step 2 by SQP with HPIPM on the stage-wise form:
    converged in at most 60 iterations (measured 24), t_f within 2 % of the paper's optimum
    (measured 7.246 s, the shooting's neighbouring optimum), and the torques replayed at 1 ms
    by numeric Pinocchio reach the grasp point within 1 mm (measured 0.15 mm) and its velocity
    within 1 mm/s."""
    planner, sw = service.planner, stagewise
    nlp1 = planner.nlp(planner.settings.step1_key)
    tf0 = 7.746
    args = (prep.bounds, prep.p_target, prep.kappa, prep.margin)
    s1 = nlp1.solve(*args, planner.coasting_guess(prep.x0, prep.p_target, nlp1.transcription.tau, tf0), np.zeros((4, nlp1.N)), tf0)
    assert s1.success, s1.status
    X2 = s1.X @ nlp1.transcription.interpolation_matrix(sw.tau).T
    U2 = s1.U @ nlp1.transcription.control_interpolation_matrix(sw.tau).T
    s2 = sw.solve(*args, X2, U2, s1.tf)
    assert s2.success, s2.status
    assert s2.iterations <= 60
    assert s2.tf == pytest.approx(PAPER_TF_S, rel=0.02)
    assert s2.constraint_violation <= 1e-6
    _assert_replay_reaches_the_grasp(service, prep, lambda t: sw.torque(s2.U, s2.tf, np.array([t]))[:, 0], s2.tf)


@pytest.mark.slow
def test_compiled_stage_is_the_symbolic_stage_value_and_jacobian(service, prep, tmp_path) -> None:
    """The compiled RK4 stage (two steps and the rates between them, to keep the compilation
    short) against the symbolic one at a random point: both outputs and their Jacobians with
    respect to (x, u0, u1, h) agree to 1e-10 (relative to the largest entry), the Jacobians
    with respect to p are the declared structural zeros, the inner rates are the arm rates
    after one step, and a second call loads the cached library without compiling."""
    problem = service.planner.problem
    built: list[str] = []
    ext = compiled_stage(problem, 2, inner_rates=True, directory=tmp_path, on_build=built.append)
    assert len(built) == 1 and "compiled the RK4 stage" in built[0]
    sym = rk4_stage(problem, 2, inner_rates=True)
    rng = np.random.default_rng(11)
    u0, u1 = rng.normal(size=4), rng.normal(size=4)
    args = [prep.x0 + 0.05 * rng.normal(size=prep.x0.size), u0, u1, 0.3, prep.p_target]
    for a, b in zip(ext(*args), sym(*args), strict=True):
        np.testing.assert_allclose(np.asarray(a.full()), np.asarray(b.full()), rtol=0, atol=1e-12)
    half = np.asarray(rk4_stage(problem, 1)(args[0], u0, (u0 + u1) / 2, 0.15, prep.p_target).full()).ravel()
    np.testing.assert_allclose(np.asarray(sym(*args)[1].full()).ravel(), half[problem.layout.arm_v], rtol=0, atol=1e-12)
    outs = [np.zeros(sym.size_out(i)) for i in range(sym.n_out())]
    J_ext = [np.asarray(j.full()) for j in ext.jacobian()(*args, *outs)]
    J_sym = [np.asarray(j.full()) for j in sym.jacobian()(*args, *outs)]
    assert len(J_ext) == len(J_sym) == 10
    for i, (a, b) in enumerate(zip(J_ext, J_sym, strict=True)):
        if i % 5 == 4:
            assert not np.any(a)  # d/dp: declared zero
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * max(1.0, np.abs(b).max()))
    again: list[str] = []
    compiled_stage(problem, 2, inner_rates=True, directory=tmp_path, on_build=again.append)
    assert again == []
    assert len(list(tmp_path.glob("rk4_stage_*.so"))) == 1  # loaded by its key, not built again
