"""The target's torque-free motion as the NLP models it (``ff_planner.ocp.target_model``),
against an independent propagation: scipy's DOP853 on the quaternion kinematics and Euler's
equations, tolerances 1e-12. Issue #12's bar: within 0.1 mm (and 0.1 mm/s) at the grasp
point over the whole window."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from ff_planner.errors import RequestError
from ff_planner.ocp.target_model import FIT_TOLERANCE_M, MotionParameters
from ff_planner.target import TargetBody, TargetMotion, TargetState, matrix_to_quat

BAR_M = 1e-4
"""Issue #12: 0.1 mm at the grasp point (and 0.1 mm/s for its velocity)."""


def _body(inertia: np.ndarray, grasp: tuple[float, float, float] = (0.4, -2.1, 0.3)) -> TargetBody:
    return TargetBody(
        mass=1200.0,
        inertia=np.asarray(inertia, dtype=float),
        shape="cylinder",
        size=(1.2, 4.0),
        grasp_point_body=np.array(grasp),
        approach_axis_body=np.array([0.0, 1.0, 0.0]),
    )


def _rotated(moments: tuple[float, float, float], rpy: tuple[float, float, float]) -> np.ndarray:
    """An inertia with the given principal moments, principal axes turned by rpy from the body's."""
    Q = pin.utils.rpyToMatrix(*rpy)
    return Q @ np.diag(moments) @ Q.T


def _motion(inertia: np.ndarray, w_deg_s: tuple[float, float, float], t0: float = 0.0) -> TargetMotion:
    state = TargetState(
        t=t0,
        com_position=np.array([0.5, 6.0, -0.4]),
        com_velocity=np.array([0.01, -0.02, 0.005]),
        orientation=matrix_to_quat(pin.utils.rpyToMatrix(0.4, -0.3, 1.1)),
        angular_velocity=np.radians(w_deg_s),
    )
    return TargetMotion(_body(inertia), state)


def _independent(motion: TargetMotion, dts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(grasp position, grasp velocity) at t_ref + dts from scipy: dq/dt = 1/2 q (x) (0, w_b),
    I dw_b/dt = -w_b x I w_b, both directions from the reference state."""
    body, st = motion.body, motion.state
    I = body.inertia  # noqa: E741
    Iinv = np.linalg.inv(I)
    q = pin.Quaternion(pin.Quaternion(st.orientation[3], *st.orientation[:3]))
    R0 = q.toRotationMatrix()
    y0 = np.concatenate([[q.w, q.x, q.y, q.z], R0.T @ st.angular_velocity])

    def f(_t: float, y: np.ndarray) -> np.ndarray:
        qw, qx, qy, qz = y[:4]
        wx, wy, wz = y[4:]
        dq = 0.5 * np.array([-qx * wx - qy * wy - qz * wz, qw * wx + qy * wz - qz * wy, qw * wy + qz * wx - qx * wz, qw * wz + qx * wy - qy * wx])
        wb = y[4:]
        return np.concatenate([dq, Iinv @ (-np.cross(wb, I @ wb))])

    pos = np.empty((len(dts), 3))
    vel = np.empty((len(dts), 3))
    for sign in (1.0, -1.0):
        idx = [k for k in range(len(dts)) if sign * dts[k] >= 0]
        if not idx:
            continue
        span = max(abs(dts[k]) for k in idx)
        if span == 0:
            sol_y = {k: y0 for k in idx}
        else:
            sol = solve_ivp(f, (0.0, sign * span), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
            sol_y = {k: sol.sol(dts[k]) for k in idx}
        for k in idx:
            y = sol_y[k]
            R = pin.Quaternion(y[0], y[1], y[2], y[3]).normalized().toRotationMatrix()
            r = R @ body.grasp_point_body
            pos[k] = st.com_position + st.com_velocity * dts[k] + r
            vel[k] = st.com_velocity + np.cross(R @ y[4:], r)
    return pos, vel


def _nlp_grasp(
    problem, motion: TargetMotion, *, ref_at_tf: bool, window_s: float, dts: np.ndarray, tf: float
) -> tuple[np.ndarray, np.ndarray, MotionParameters]:
    from ff_planner.ocp.problem import TargetParameters

    layout = problem.layout
    base_reference = layout.reference_of(problem.chaser.configuration(np.zeros(problem.chaser.n_arm)))
    params = TargetParameters.of(motion, ref_at_tf=ref_at_tf, h0=np.zeros(layout.n_momentum), window_s=window_s, base_reference=base_reference)
    p = params.pack()
    pos, vel = [], []
    for dt in dts:
        t = dt + (tf if ref_at_tf else 0.0)
        g, v, _, _ = problem.target_grasp(t, tf, p)
        pos.append(np.asarray(g.full()).ravel())
        vel.append(np.asarray(v.full()).ravel())
    return np.array(pos), np.array(vel), params.motion


CASES = {
    # name: (principal moments, principal axes' turn, w_0 [deg/s]) ; expected form
    "steady spin about a principal axis": (((600.0, 600.0, 600.0), (0.0, 0.0, 0.0), (0.0, 0.0, -5.0)), "steady"),
    "axisymmetric, nutating (Vega-like)": (((5200.0, 5200.0, 900.0), (0.2, -0.1, 0.3), (1.5, -1.0, 4.0)), "axisymmetric"),
    "triaxial, tumbling": (((300.0, 500.0, 800.0), (0.3, 0.2, -0.5), (3.0, 1.0, -5.0)), "fitted"),
    "triaxial near its middle axis": (((300.0, 500.0, 800.0), (0.0, 0.0, 0.0), (0.3, 6.0, 0.3)), "fitted"),
}


@pytest.fixture(scope="module")
def problem_3d():
    from ff_planner.model import load_chaser
    from ff_planner.ocp.problem import CaptureProblem
    from ff_planner.paths import config_dir
    from ff_planner.scenario import load_scenario

    sc = load_scenario(config_dir() / "scenarios" / "sc_target_3d.yaml")
    return CaptureProblem(load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame))


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("ref_at_tf", [False, True], ids=["state at t0", "state at contact"])
def test_nlp_target_motion_matches_an_independent_propagation(problem_3d, name: str, ref_at_tf: bool) -> None:
    (moments, rpy, w), form = CASES[name]
    motion = _motion(_rotated(moments, rpy), w, t0=0.0)
    window, tf = 30.0, 30.0
    dts = np.linspace(-window, 0.0, 241) if ref_at_tf else np.linspace(0.0, window, 241)
    pos, vel, params = _nlp_grasp(problem_3d, motion, ref_at_tf=ref_at_tf, window_s=window, dts=dts, tf=tf)
    ref_pos, ref_vel = _independent(motion, dts)
    assert params.form == form
    err_p = np.linalg.norm(pos - ref_pos, axis=1).max()
    err_v = np.linalg.norm(vel - ref_vel, axis=1).max()
    assert err_p <= BAR_M, f"{name}: grasp point off by {1000 * err_p:.3g} mm"
    assert err_v <= BAR_M, f"{name}: grasp velocity off by {1000 * err_v:.3g} mm/s"
    if form != "steady":
        # the checker can fail: the steady-spin model of the same estimate misses by far more
        w0 = np.asarray(motion.state.angular_velocity)
        R0 = pin.Quaternion(motion.state.orientation[3], *motion.state.orientation[:3]).toRotationMatrix()
        st, g = motion.state, motion.body.grasp_point_body
        steady = np.array([st.com_position + st.com_velocity * dt + pin.exp3(w0 * dt) @ R0 @ g for dt in dts])
        assert np.linalg.norm(steady - ref_pos, axis=1).max() > 100 * BAR_M


def test_the_fit_is_refused_when_it_misses_its_tolerance() -> None:
    # 40 deg/s of triaxial tumbling over 120 s: far more structure than 24 terms hold
    motion = _motion(_rotated((300.0, 500.0, 800.0), (0.3, 0.2, -0.5)), (25.0, 10.0, -30.0))
    with pytest.raises(RequestError, match="Chebyshev terms within"):
        MotionParameters.of(motion, (0.0, 120.0))
    ok = MotionParameters.of(_motion(_rotated((300.0, 500.0, 800.0), (0.3, 0.2, -0.5)), (3.0, 1.0, -5.0)), (0.0, 30.0))
    assert 0.0 < ok.fit_error_m <= FIT_TOLERANCE_M


def test_an_axisymmetric_body_is_recognised_whatever_its_body_axes() -> None:
    # the symmetry axis along body x after a turn of the principal axes; the closed form's
    # symmetry axis is that eigenvector, its rates those of I w_b = h
    motion = _motion(_rotated((900.0, 5200.0, 5200.0), (0.0, 0.7, 0.0)), (2.0, 1.0, -3.0))
    p = MotionParameters.of(motion, (0.0, 20.0))
    assert p.form == "axisymmetric"
    h = motion.angular_momentum_com
    np.testing.assert_allclose(p.a1, h / np.linalg.norm(h), atol=1e-12)
    assert p.r1 == pytest.approx(np.linalg.norm(h) / 5200.0, rel=1e-9)
    R, w = p.evaluate(0.0)
    np.testing.assert_allclose(w, motion.state.angular_velocity, atol=1e-12)
    # a slightly triaxial estimate of the same body is fitted, and agrees to the tolerance
    near = dc.replace(motion.body, inertia=_rotated((900.0, 5200.0, 5210.0), (0.0, 0.7, 0.0)))
    assert MotionParameters.of(TargetMotion(near, motion.state), (0.0, 20.0)).form == "fitted"
