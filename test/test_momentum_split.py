"""Eq. 4-5 from ccrba against an independent sum over bodies; the Eq. 12 pre-load and the point
its target momentum is taken about (``momentum_to_balance``)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.errors import SettingsError
from ff_planner.momentum import momentum_split, momentum_to_balance, preload_base_velocity
from ff_planner.paths import config_dir
from ff_planner.scenario import load_scenario
from ff_planner.target import TargetMotion, TargetState


def _angular_momentum_about_origin(model: pin.Model, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sum over bodies of r_i x m_i v_i + R_i I_i R_i^T w_i (world frame), and P."""
    d = model.createData()
    pin.forwardKinematics(model, d, q, v)
    L = np.zeros(3)
    P = np.zeros(3)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        oMi = d.oMi[j]
        R = oMi.rotation
        com = oMi.act(inertia.lever)
        vel = d.v[j]  # body velocity in the joint frame
        v_com_local = vel.linear + np.cross(vel.angular, inertia.lever)
        v_com = R @ v_com_local
        w = R @ vel.angular
        L += np.cross(com, inertia.mass * v_com) + R @ inertia.inertia @ R.T @ w
        P += inertia.mass * v_com
    return L, P


def test_split_sums_to_the_total_angular_momentum(chaser) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v = chaser.random_state(rng)
        split = momentum_split(chaser, q, v)
        L, P = _angular_momentum_about_origin(chaser.model, q, v)
        np.testing.assert_allclose(split.L, L, atol=1e-9)
        np.testing.assert_allclose(split.P, P, atol=1e-9)
        # Locking the arm leaves only the base part; stopping the base only the arm part.
        v_base_only = v.copy()
        v_base_only[chaser.nv_base :] = 0
        s_b = momentum_split(chaser, q, v_base_only)
        np.testing.assert_allclose(s_b.L_bm, 0, atol=1e-12)
        np.testing.assert_allclose(s_b.L_b, split.L_b, atol=1e-9)


def test_preload_matches_eq_12(chaser) -> None:
    rng = np.random.default_rng(4)
    q, _ = chaser.random_state(rng)
    L_t = np.array([0.0, 0.0, -50.55]) if chaser.root_joint == "planar" else np.array([3.0, -7.0, -50.55])
    v = preload_base_velocity(chaser, q, L_t)
    split = momentum_split(chaser, q, v)
    np.testing.assert_allclose(v[chaser.nv_base :], 0)
    # A planar base moves in x, y and turns about z: only those components are set (a 3D arm
    # bent out of the plane can carry x/y angular momentum that a planar base cannot cancel).
    lin, ang = ([0, 1], [2]) if chaser.root_joint == "planar" else ([0, 1, 2], [0, 1, 2])
    np.testing.assert_allclose(split.P[lin], 0, atol=1e-9)
    np.testing.assert_allclose(split.L_b[ang], -L_t[ang], atol=1e-9)
    np.testing.assert_allclose((split.L + L_t)[ang], 0, atol=1e-9)  # L_c(t0) = L_b(t0) = -L_t


def _drifting_sc_target(chaser) -> TargetMotion:
    """The paper's S/C target body spinning -5 deg/s, drifting 3.6 cm/s (in the plane for a
    planar chaser)."""
    body = load_scenario(config_dir() / "scenarios" / "paper_sc_target.yaml").target.body
    drift = np.array([0.02, -0.03, 0.0 if chaser.root_joint == "planar" else 0.01])
    state = TargetState(0.0, np.array([0.3, 5.2, 0.0]), drift, np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, math.radians(-5.0)]))
    return TargetMotion(body, state)


def test_the_stack_preload_leaves_the_captured_stack_no_angular_momentum(chaser) -> None:
    """Pre-loaded against L_t about the stack's centre of mass, chaser and target together hold
    no angular momentum about that centre (what turns the stack after capture); against L_t
    about the origin they keep -c_s x m_t v_t. The first does not depend on when along the
    drift it is evaluated; for a target that does not drift both are L_t."""
    q, _ = chaser.random_state(np.random.default_rng(5))
    motion = _drifting_sc_target(chaser)
    m_t, M_c = motion.body.mass, chaser.total_mass
    p_t = m_t * np.asarray(motion.state.com_velocity)
    rows = [2] if chaser.root_joint == "planar" else [0, 1, 2]
    kept = {}
    for reference in ("stack", "origin"):
        v = preload_base_velocity(chaser, q, momentum_to_balance(chaser, q, motion, reference))
        split = momentum_split(chaser, q, v)
        c_s = (M_c * split.com + m_t * np.asarray(motion.state.com_position)) / (M_c + m_t)
        kept[reference] = (split.L + motion.angular_momentum() - np.cross(c_s, split.P + p_t))[rows]
        expected_origin = -np.cross(c_s, p_t)[rows]
    assert np.linalg.norm(kept["stack"]) < 1e-9 * np.linalg.norm(motion.angular_momentum())
    np.testing.assert_allclose(kept["origin"], expected_origin, atol=1e-9)
    assert np.linalg.norm(kept["origin"]) > 1.0  # N m s: the choice matters for this drift
    later = momentum_to_balance(chaser, q, motion.retimed(30.0))
    np.testing.assert_allclose(later, momentum_to_balance(chaser, q, motion), atol=1e-9)
    st = motion.state
    still = TargetMotion(motion.body, TargetState(0.0, st.com_position, np.zeros(3), st.orientation, st.angular_velocity))
    for reference in ("stack", "origin"):
        np.testing.assert_allclose(momentum_to_balance(chaser, q, still, reference), still.angular_momentum(), atol=1e-12)
    with pytest.raises(SettingsError, match="preload_reference must be one of"):
        momentum_to_balance(chaser, q, motion, "centre")


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def test_split_matches_the_spacedyn_sums(chaser) -> None:
    """L_b = H~_w w_b, L_bm = H~_wphi dphi (Yoshida / Dimitrov's SpaceDyn form), written as
    sums over the bodies with numeric Pinocchio Jacobians, not with ccrba:
      H~_w    = sum_j I_j + m_j [r_j - r_g]x^T [r_j - r_g]x
      H~_wphi = sum_j I_j J_Rj + m_j [r_j - r_g]x J_Tj   (arm columns, base held still)
    """
    m = chaser.model
    d = m.createData()
    nb = chaser.nv_base
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, v = chaser.random_state(rng)
        pin.forwardKinematics(m, d, q, v)
        pin.computeJointJacobians(m, d, q)
        bodies = []
        for j in range(1, m.njoints):
            Y = m.inertias[j]
            oMi = d.oMi[j]
            r = oMi.act(Y.lever)
            J = pin.getJointJacobian(m, d, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            J_T = J[:3] - _skew(r - oMi.translation) @ J[3:]
            bodies.append((Y.mass, r, oMi.rotation @ Y.inertia @ oMi.rotation.T, J_T, J[3:]))
        M = sum(b[0] for b in bodies)
        r_g = sum(b[0] * b[1] for b in bodies) / M
        H_w = sum(I + mass * _skew(r - r_g).T @ _skew(r - r_g) for mass, r, I, _, _ in bodies)  # noqa: E741
        H_wphi = sum(I @ JR[:, nb:] + mass * _skew(r - r_g) @ JT[:, nb:] for mass, r, I, JT, JR in bodies)  # noqa: E741
        P = sum(mass * JT @ v for mass, _, _, JT, _ in bodies)
        R_b = d.oMi[1].rotation
        w_local = np.array([0.0, 0.0, v[2]]) if chaser.root_joint == "planar" else v[3:6]
        split = momentum_split(chaser, q, v)
        np.testing.assert_allclose(split.L_b, H_w @ (R_b @ w_local), atol=1e-9)
        np.testing.assert_allclose(split.L_bm, H_wphi @ v[nb:], atol=1e-9)
        np.testing.assert_allclose(split.L_p, np.cross(r_g, P), atol=1e-9)
