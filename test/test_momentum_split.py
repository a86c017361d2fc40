"""Eq. 4-5 from ccrba against an independent sum over bodies; the Eq. 12 pre-load."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ff_planner.momentum import momentum_split, preload_base_velocity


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


def test_split_sums_to_the_total_angular_momentum(chaser) -> None:  # noqa: ANN001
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


def test_preload_matches_eq_12(chaser) -> None:  # noqa: ANN001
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
