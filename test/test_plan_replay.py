"""What ff_planner publishes stands on its own: a consumer replaying the plan file (torques
linearly interpolated, numeric Pinocchio) or the JointTrajectory (joint_trajectory_controller's
quintic splines through positions, velocities and accelerations) gets the planned motion.
The replays here are written independently of ff_planner.verify."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.interpolation import uniform_times
from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService

SCENARIOS = config_dir() / "scenarios"
REPLAY_POSITION_TOL = 0.002  # m, issue #8
REPLAY_VELOCITY_TOL = 0.002  # m/s
SPLINE_TOL = 0.001  # m, CONTRACTS.md: the JointTrajectory reproduces the solution within 1 mm


@pytest.fixture(scope="module")
def service():
    sc = load_scenario(SCENARIOS / "paper_sc_target.yaml")
    return PlanningService(load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame), PlannerSettings())


@pytest.fixture(scope="module", params=["paper_sc_target", "paper_vega_rb"])
def plan_file(request, service, tmp_path_factory):
    sc = load_scenario(SCENARIOS / f"{request.param}.yaml")
    plan = service.plan(request_from_scenario(sc, service.chaser), name=request.param)
    assert plan.solved, plan.status_text
    path = plan.save(tmp_path_factory.mktemp("plans") / f"{request.param}.json")
    return json.loads(path.read_text())


def _initial_state(model: pin.Model, data: dict) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) at t = 0 from the file: planar base (x, y, yaw), velocities world -> local."""
    p, quat = np.array(data["base_position"][0]), np.array(data["base_orientation"][0])
    R = pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix()
    v_lin = R.T @ np.array(data["base_linear_velocity"][0])
    w = R.T @ np.array(data["base_angular_velocity"][0])
    q = np.concatenate([p[:2], [R[0, 0], R[1, 0]], data["q_arm"][0]])
    v = np.concatenate([v_lin[:2], [w[2]], data["v_arm"][0]])
    return q, v


def _grasp_at_tf(model: pin.Model, q: np.ndarray, v: np.ndarray, frame: str) -> tuple[np.ndarray, np.ndarray]:
    d = model.createData()
    pin.forwardKinematics(model, d, q, v)
    pin.updateFramePlacements(model, d)
    fid = model.getFrameId(frame)
    return d.oMf[fid].translation.copy(), pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED).linear.copy()


def _model(data: dict) -> pin.Model:
    model = pin.buildModelFromUrdf(str(config_dir().parent / data["urdf"]), pin.JointModelPlanar())
    model.gravity = pin.Motion.Zero()
    return model


@pytest.mark.slow
def test_the_plan_file_replays_with_linear_torques(plan_file) -> None:
    """The file alone, replayed by ``ff_planner.sim.gnc_truth.replay_plan_file`` (its
    initial state, linear torques, RK4 on the manifold with Pinocchio's ABA: independent of
    ``ff_planner.verify``; the streaming GNC client checks the node's files with it too)."""
    from ff_planner.sim.gnc_truth import replay_plan_file

    data = plan_file
    t = np.array(data["t"])
    assert np.max(np.diff(t)) <= 0.01 + 1e-12 and len(t) >= 200  # sample_period_s default
    p, pv = replay_plan_file(data)
    assert np.linalg.norm(p - data["target"]["grasp_position_tf"]) <= REPLAY_POSITION_TOL
    assert np.linalg.norm(pv - data["target"]["grasp_velocity_tf"]) <= REPLAY_VELOCITY_TOL
    # the file's own check says the same, with the numbers
    checks = {c["name"]: c for c in data["verification"]["checks"]}
    assert checks["file replay position"]["passed"] and checks["file replay velocity"]["passed"]


def _quintic(t0: float, t1: float, p0, v0, a0, p1, v1, a1):
    """Coefficients of the quintic with the given boundary values (as the JTC builds them)."""
    T = t1 - t0
    c0, c1, c2 = p0, v0, a0 / 2
    A = np.array([[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]])
    rhs = np.array([p1 - c0 - c1 * T - c2 * T**2, v1 - c1 - 2 * c2 * T, a1 - 2 * c2])
    c3, c4, c5 = np.linalg.solve(A, rhs)
    return np.array([c0, c1, c2, c3, c4, c5])


def test_the_joint_trajectory_spline_reproduces_the_grasp(plan_file, service) -> None:
    from ff_planner.plan import Plan

    plan = Plan.from_dict(plan_file)
    times = uniform_times(plan.tf, 0.05)  # trajectory_point_period_s default
    Qp, Vp, Ap, _ = plan.arm_at(times)
    model = _model(plan_file)
    d = model.createData()
    n_arm = len(plan.joint_names)
    coeffs = [
        [_quintic(times[k], times[k + 1], Qp[k, j], Vp[k, j], Ap[k, j], Qp[k + 1, j], Vp[k + 1, j], Ap[k + 1, j]) for j in range(n_arm)]
        for k in range(len(times) - 1)
    ]

    def arm(time_s: float) -> tuple[np.ndarray, np.ndarray]:
        k = min(int(np.searchsorted(times, time_s, side="right")) - 1, len(times) - 2)
        s = time_s - times[k]
        c = np.array(coeffs[k])
        return c @ s ** np.arange(6), c[:, 1:] @ (np.arange(1, 6) * s ** np.arange(5))

    # a position-controlled arm: the base moves so that the momentum keeps its initial value
    q, v = _initial_state(model, plan_file)
    rows = [0, 1, 5]

    def momentum_map(qq: np.ndarray) -> np.ndarray:
        Ag = pin.computeCentroidalMap(model, d, qq)
        c = d.com[0]
        T = np.eye(6)
        T[3:, :3] = pin.skew(c)
        return (T @ Ag)[rows]

    h0 = momentum_map(q) @ v

    def base_rate(time_s: float, qq: np.ndarray) -> np.ndarray:
        qa, va = arm(time_s)
        qq = np.concatenate([qq[:4], qa])
        A = momentum_map(qq)
        vb = np.linalg.solve(A[:, :3], h0 - A[:, 3:] @ va)
        return np.concatenate([vb, va])

    steps = 4000
    h = plan.tf / steps
    for k in range(steps):
        s = k * h
        k1 = base_rate(s, q)
        k2 = base_rate(s + h / 2, pin.integrate(model, q, h / 2 * k1))
        k3 = base_rate(s + h / 2, pin.integrate(model, q, h / 2 * k2))
        k4 = base_rate(s + h, pin.integrate(model, q, h * k3))
        q = pin.integrate(model, q, h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    qa, va = arm(plan.tf)
    q = np.concatenate([q[:4], qa])
    p, _ = _grasp_at_tf(model, q, base_rate(plan.tf, q), plan.grasp_frame)
    assert np.linalg.norm(p - plan_file["target"]["grasp_position_tf"]) <= SPLINE_TOL


def test_the_figure_draws_the_arm_where_the_plan_puts_it(plan_file, service, tmp_path) -> None:
    # the arm's chain (forward kinematics of the file's base pose and arm angles, as the
    # RViz markers draw it) ends on the plan's grasp frame and starts at its base
    from ff_planner.arm_pose import arm_chains
    from ff_planner.plan import Plan
    from ff_planner.plots import plot_plan

    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan_file))
    plan = Plan.load(path)
    times = np.array([0.0, 0.5 * plan.tf, plan.tf])
    chains = arm_chains(service.chaser, plan, times)
    for chain, tk in zip(chains, times, strict=True):
        k = int(np.searchsorted(plan.t, tk))
        assert chain.shape == (service.chaser.model.njoints, 3)
        np.testing.assert_allclose(chain[-1], plan.grasp_position[k], atol=1e-9)
        np.testing.assert_allclose(chain[0], plan.base_position[k], atol=1e-9)
    assert plot_plan(plan, tmp_path / "plan.png").stat().st_size > 10_000
