"""CasADi derivatives of the bridge's ABA against finite differences and Pinocchio's
analytical ABA derivatives, in the tangent space of the configuration manifold."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

STEP = 1e-6
FD_TOL = 1e-6  # central differences: O(h^2) truncation plus O(eps / h) round-off
ANALYTIC_TOL = 1e-8


def test_aba_jacobians(chaser) -> None:
    m, s = chaser.model, chaser.symbolic
    nv = m.nv
    dq = ca.SX.sym("dq", nv)
    q_sym = ca.SX.sym("q", m.nq)
    v_sym = ca.SX.sym("v", nv)
    tau_sym = ca.SX.sym("tau", nv)
    a = s.aba(s.integrate(q_sym, dq), v_sym, tau_sym)
    jac = ca.Function(
        "aba_jac",
        [q_sym, dq, v_sym, tau_sym],
        [ca.jacobian(a, dq), ca.jacobian(a, v_sym), ca.jacobian(a, tau_sym)],
    )
    rng = np.random.default_rng(7)
    d = m.createData()
    for _ in range(5):
        q, v = chaser.random_state(rng)
        tau = rng.normal(size=nv)
        Jq, Jv, Jt = (x.full() for x in jac(q, np.zeros(nv), v, tau))
        fd_q = np.column_stack(
            [
                (pin.aba(m, d, pin.integrate(m, q, STEP * e), v, tau)
                 - pin.aba(m, d, pin.integrate(m, q, -STEP * e), v, tau)) / (2 * STEP)
                for e in np.eye(nv)
            ]
        )
        fd_v = np.column_stack(
            [(pin.aba(m, d, q, v + STEP * e, tau) - pin.aba(m, d, q, v - STEP * e, tau)) / (2 * STEP) for e in np.eye(nv)]
        )
        scale = max(1.0, np.abs(fd_q).max())
        np.testing.assert_allclose(Jq, fd_q, atol=FD_TOL * scale, err_msg="d aba / dq vs finite differences")
        np.testing.assert_allclose(Jv, fd_v, atol=FD_TOL * max(1.0, np.abs(fd_v).max()), err_msg="d aba / dv vs FD")
        pin.computeABADerivatives(m, d, q, v, tau)
        np.testing.assert_allclose(Jq, d.ddq_dq, atol=ANALYTIC_TOL * scale, err_msg="d aba / dq vs Pinocchio")
        np.testing.assert_allclose(Jv, d.ddq_dv, atol=ANALYTIC_TOL * max(1.0, np.abs(Jv).max()), err_msg="d aba / dv")
        Minv = np.asarray(d.Minv)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        np.testing.assert_allclose(Jt, Minv, atol=ANALYTIC_TOL * max(1.0, np.abs(Minv).max()), err_msg="d aba / dtau = M^-1")
