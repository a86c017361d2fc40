"""Torque-free target motion: steady spin in closed form, general tumbling by RK4."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.target import TargetBody, TargetMotion, TargetState, matrix_to_quat


def _body(inertia: np.ndarray) -> TargetBody:
    return TargetBody(
        mass=900.0,
        inertia=inertia,
        shape="box",
        size=(2.0, 2.0, 2.0),
        grasp_point_body=np.array([0.0, -1.6, 0.0]),
        approach_axis_body=np.array([0.0, 1.0, 0.0]),
    )


def _state(w: np.ndarray, quat: np.ndarray | None = None) -> TargetState:
    return TargetState(
        t=0.0,
        com_position=np.array([0.3, 5.2, 0.0]),
        com_velocity=np.array([0.01, 0.0, 0.0]),
        orientation=np.array([0.0, 0.0, 0.0, 1.0]) if quat is None else quat,
        angular_velocity=w,
    )


def test_flat_spin_is_a_steady_rotation() -> None:
    w = np.radians([0.0, 0.0, -5.0])
    m = TargetMotion(_body(np.diag([579.28, 579.28, 579.28])), _state(w))
    assert m.is_steady_rotation
    R, w_t = m.rotation_and_rate(12.0)
    np.testing.assert_allclose(R, pin.utils.rpyToMatrix(0, 0, np.radians(-60.0)), atol=1e-12)
    np.testing.assert_allclose(w_t, w)
    np.testing.assert_allclose(m.angular_momentum_com, [0, 0, 579.28 * w[2]])
    # L_t about the origin includes c x m v
    np.testing.assert_allclose(m.angular_momentum(), m.angular_momentum_com + np.cross([0.3, 5.2, 0], [9.0, 0, 0]))


def test_general_tumbling_conserves_momentum_and_energy() -> None:
    inertia = np.diag([300.0, 500.0, 800.0])
    w = np.radians([3.0, 1.0, -5.0])  # not along a principal axis: it nutates
    quat = matrix_to_quat(pin.utils.rpyToMatrix(0.3, -0.2, 0.7))
    m = TargetMotion(_body(inertia), _state(w, quat), max_step_s=0.01)
    assert not m.is_steady_rotation
    h0, T0 = m.angular_momentum_com, m.kinetic_energy()
    for t in (7.0, 30.0, -15.0):
        st = m.state_at(t)
        later = TargetMotion(m.body, st)
        np.testing.assert_allclose(later.angular_momentum_com, h0, rtol=1e-9)
        assert later.kinetic_energy() == pytest.approx(T0, rel=1e-9)
    # w changes direction in the world (it is not a steady rotation), h does not
    assert np.linalg.norm(m.rotation_and_rate(30.0)[1] - w) > 1e-3
    # halving the step changes the 30 s orientation by less than 1e-9 rad (RK4 has converged)
    R1, _ = m.rotation_and_rate(30.0)
    R2, _ = TargetMotion(m.body, m.state, max_step_s=0.005).rotation_and_rate(30.0)
    assert np.linalg.norm(pin.log3(R1.T @ R2)) < 1e-9


@pytest.mark.parametrize("w_deg", [[0.0, 0.0, -5.0], [3.0, 1.0, -5.0]], ids=["flat_spin", "tumbling"])
def test_grasp_velocity_is_the_derivative_of_its_position(w_deg: list[float]) -> None:
    m = TargetMotion(_body(np.diag([300.0, 500.0, 800.0])), _state(np.radians(w_deg)), max_step_s=0.001)
    h = 1e-3
    p_minus, _, _ = m.grasp(10.0 - h)
    p_plus, _, _ = m.grasp(10.0 + h)
    _, v, axis = m.grasp(10.0)
    np.testing.assert_allclose(v, (p_plus - p_minus) / (2 * h), atol=1e-6)
    assert np.linalg.norm(axis) == pytest.approx(1.0)


@pytest.mark.parametrize("w_deg", [[0.0, 0.0, -5.0], [3.0, 1.0, -5.0]], ids=["flat_spin", "tumbling"])
def test_grasps_at_many_times_are_grasp_at_each(w_deg: list[float]) -> None:
    """The batched query (prechecks' contact grid) against one ``grasp`` per time, before and
    after the state's time, unsorted, with a repeat."""
    m = TargetMotion(_body(np.diag([300.0, 500.0, 800.0])), _state(np.radians(w_deg)))
    times = np.array([12.0, -7.5, 0.0, 3.25, 12.0, 60.0, -0.01])
    P, V, A = m.grasps(times)
    assert P.shape == V.shape == A.shape == (len(times), 3)
    for k, t in enumerate(times):
        p, v, a = m.grasp(float(t))
        np.testing.assert_allclose(P[k], p, atol=1e-12)
        np.testing.assert_allclose(V[k], v, atol=1e-12)
        np.testing.assert_allclose(A[k], a, atol=1e-12)
    assert not np.allclose(P[0], P[1])  # the times are not all answered alike


def test_tumbling_stays_on_so3_and_converges_at_fourth_order() -> None:
    inertia = np.diag([300.0, 500.0, 800.0])
    quat = matrix_to_quat(pin.utils.rpyToMatrix(0.3, -0.2, 0.7))
    state = _state(np.radians([20.0, 5.0, -30.0]), quat)  # fast, strongly nutating
    body = _body(inertia)
    ref, _ = TargetMotion(body, state, max_step_s=0.002).rotation_and_rate(60.0)
    errors = []
    for step in (0.2, 0.1):
        R, _ = TargetMotion(body, state, max_step_s=step).rotation_and_rate(60.0)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-13)  # a rotation, not just near one
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)
        errors.append(np.linalg.norm(pin.log3(ref.T @ R)))
    order = np.log2(errors[0] / errors[1])
    assert 3.5 < order < 4.5, (errors, order)


def test_retimed_motion_is_the_same_motion() -> None:
    m = TargetMotion(_body(np.diag([300.0, 500.0, 800.0])), _state(np.radians([3.0, 1.0, -5.0])))
    later = m.retimed(4.0)
    assert later.state.t == 0.0
    for dt in (0.0, 2.5):
        p1, v1, a1 = m.grasp(4.0 + dt)
        p2, v2, a2 = later.grasp(dt)
        np.testing.assert_allclose(p1, p2, atol=1e-9)
        np.testing.assert_allclose(v1, v2, atol=1e-9)
        np.testing.assert_allclose(a1, a2, atol=1e-9)
