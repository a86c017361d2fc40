"""Transcription building blocks: exact on polynomials they should be exact on."""

from __future__ import annotations

import numpy as np
import pytest

from ff_planner.transcription import get_transcription
from ff_planner.transcription.chebyshev_lobatto import ChebyshevLobatto


@pytest.mark.parametrize("n", [5, 30, 31])
def test_chebyshev_differentiation_and_quadrature_are_exact_for_polynomials(n: int) -> None:
    c = ChebyshevLobatto(n)
    s = 2 * c.tau - 1
    for k in range(n):
        dk = k * s ** (k - 1) if k else np.zeros_like(s)
        np.testing.assert_allclose(c.D @ s**k, dk, atol=1e-9 * max(1, k) ** 2)
    for k in range(n):  # Clenshaw-Curtis on n points: exact to degree n - 1
        exact = 2.0 / (k + 1) if k % 2 == 0 else 0.0
        assert c.weights @ s**k == pytest.approx(exact, abs=1e-12)


@pytest.mark.parametrize("method", ["trapezoidal", "chebyshev_lobatto"])
def test_interpolation_reproduces_node_values_and_its_own_class(method: str) -> None:
    tr = get_transcription(method, 12)
    tau = tr.tau
    assert tau[0] == 0.0 and tau[-1] == 1.0 and np.all(np.diff(tau) > 0)
    np.testing.assert_allclose(tr.interpolation_matrix(tau), np.eye(12), atol=1e-14)
    q = np.linspace(0, 1, 37)
    W = tr.interpolation_matrix(q)
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    if method == "trapezoidal":
        np.testing.assert_allclose(W @ (3 * tau + 1), 3 * q + 1, atol=1e-14)
    else:
        np.testing.assert_allclose(W @ tau**11, q**11, atol=1e-12)


def test_unknown_method_is_refused() -> None:
    from ff_planner.errors import FFPlannerError

    with pytest.raises(FFPlannerError, match="unknown transcription method 'radau'"):
        get_transcription("radau", 10)


@pytest.mark.parametrize(("nodes", "degree"), [(21, 4), (30, 4), (13, 3)])
def test_radau_segments_differentiate_and_integrate_polynomials_exactly(nodes: int, degree: int) -> None:
    """Each segment's defect rows differentiate polynomials of its degree exactly; the
    quadrature is exact to degree 2 n_k - 2 on every segment, so to 2 min(n_k) - 2 overall;
    the state interpolant reproduces such polynomials between nodes."""
    from ff_planner.transcription.hp_radau import HPRadau

    tr = HPRadau(nodes, degree)
    tau = tr.tau
    assert tau[0] == 0.0 and tau[-1] == 1.0 and np.all(np.diff(tau) > 0)
    assert sum(tr.segment_points) == nodes - 1 and max(tr.segment_points) <= degree
    n_min = min(tr.segment_points)
    for k in range(n_min + 1):
        # d/ds on each segment = (h_k / 2) d/dtau: D x = scale * dx/dtau
        dk = k * tau ** (k - 1) if k else np.zeros_like(tau)
        np.testing.assert_allclose(tr.D @ tau**k, tr.scale * dk[1:], atol=1e-12)
    for k in range(2 * n_min - 1):
        assert tr.weights @ tau**k == pytest.approx(1.0 / (k + 1), abs=1e-13), k
    q = np.linspace(0.0, 1.0, 53)
    np.testing.assert_allclose(tr.interpolation_matrix(q) @ tau**n_min, q**n_min, atol=1e-12)
    np.testing.assert_allclose(tr.interpolation_matrix(tau), np.eye(nodes), atol=1e-14)
    # controls: degree n_k - 1 through the collocation points; node 0 tied to segment 0's
    C = tr.control_equalities()
    u = 2.0 - 3.0 * tau + tau ** (n_min - 1)
    np.testing.assert_allclose(C @ u, 0.0, atol=1e-12)
    np.testing.assert_allclose(tr.control_interpolation_matrix(q) @ u, 2.0 - 3.0 * q + q ** (n_min - 1), atol=1e-12)


@pytest.mark.parametrize(("nodes", "degree"), [(29, 7), (31, 5), (12, 3)])
def test_chebyshev_segments_differentiate_integrate_and_interpolate_polynomials_exactly(nodes: int, degree: int) -> None:
    """Each defect row differentiates polynomials of its segment's degree exactly (at the
    joins, from both sides); the Clenshaw-Curtis weights integrate them; the interpolant is
    each segment's own polynomial, continuous at the joins."""
    from ff_planner.transcription.hp_chebyshev import HPChebyshev

    tr = HPChebyshev(nodes, degree)
    tau = tr.tau
    assert tau[0] == 0.0 and tau[-1] == 1.0 and np.all(np.diff(tau) > 0)
    assert sum(tr.segment_intervals) == nodes - 1 and max(tr.segment_intervals) <= degree
    joins = tr.segment_first_node[1:-1]
    assert len(tr.defect_nodes) == nodes + len(joins)  # one more row at each join
    np.testing.assert_array_equal(np.bincount(tr.defect_nodes)[joins], 2)
    n_min = min(tr.segment_intervals)
    for k in range(n_min + 1):
        dk = k * tau ** (k - 1) if k else np.zeros_like(tau)
        np.testing.assert_allclose(tr.D @ tau**k, tr.scale * dk[tr.defect_nodes], atol=1e-11)
        assert tr.weights @ tau**k == pytest.approx(1.0 / (k + 1), abs=1e-13), k
    q = np.linspace(0.0, 1.0, 61)
    np.testing.assert_allclose(tr.interpolation_matrix(q) @ tau**n_min, q**n_min, atol=1e-12)
    np.testing.assert_allclose(tr.interpolation_matrix(tau), np.eye(nodes), atol=1e-14)
    # a kink the segments can represent: |tau - join| is a polynomial on each segment
    kink = np.abs(tau - tau[joins[0]])
    np.testing.assert_allclose(tr.interpolation_matrix(q) @ kink, np.abs(q - tau[joins[0]]), atol=1e-12)


def test_one_chebyshev_segment_is_the_paper_transcription() -> None:
    from ff_planner.transcription.hp_chebyshev import HPChebyshev

    one, paper = HPChebyshev(30, 29), ChebyshevLobatto(30)
    np.testing.assert_allclose(one.tau, paper.tau, atol=1e-15)
    np.testing.assert_allclose(one.D, paper.D, atol=1e-12)
    np.testing.assert_allclose(one.scale, 0.5)
    np.testing.assert_allclose(one.weights, 0.5 * paper.weights, atol=1e-15)
    q = np.linspace(0.0, 1.0, 41)
    np.testing.assert_allclose(one.interpolation_matrix(q), paper.interpolation_matrix(q), atol=1e-13)


@pytest.mark.parametrize(("nodes", "degree", "match"), [(29, 1, "at least 2"), (4, 2, "fewer than 2 intervals")])
def test_chebyshev_segments_refuse_segments_too_short(nodes: int, degree: int, match: str) -> None:
    from ff_planner.errors import SettingsError
    from ff_planner.transcription.hp_chebyshev import HPChebyshev

    with pytest.raises(SettingsError, match=match):
        HPChebyshev(nodes, degree)


@pytest.mark.parametrize(
    ("method", "nodes"), [("chebyshev_lobatto", 21), ("hp_chebyshev", 29), ("hp_radau", 21), ("hp_radau", 41), ("trapezoidal", 41)]
)
def test_each_transcription_solves_a_known_optimal_control_problem(method: str, nodes: int) -> None:
    """min int_0^1 u^2 dt, x'' = u, from rest at 0 to rest at 1: u* = 6 - 12 t, J* = 12. The
    collocation schemes hit it to 1e-9 (the solution is a polynomial they represent), the
    trapezoidal rule to 0.5 %; a transcription whose discretisation the optimiser can exploit
    (an unseen control, an over-determined join) lands below J* and fails here."""
    import casadi as ca

    tr = get_transcription(method, nodes)
    X, U = ca.MX.sym("X", 2, nodes), ca.MX.sym("U", 1, nodes)
    g = [ca.vec(tr.defects(X, ca.vertcat(X[1, :], U), 1.0)), X[:, 0], X[:, -1] - ca.DM([1.0, 0.0])]
    C = tr.control_equalities()
    if C is not None:
        g.append(ca.DM(C) @ U.T)
    nlp = {"x": ca.vertcat(ca.vec(X), ca.vec(U)), "f": tr.integral(U**2, 1.0), "g": ca.vertcat(*g)}
    solver = ca.nlpsol("toy", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
    res = solver(x0=0, lbg=0, ubg=0)
    w = res["x"].full().ravel()
    u = w[2 * nodes :]
    q = np.linspace(0.0, 1.0, 101)
    u_q = tr.control_interpolation_matrix(q) @ u
    if method == "trapezoidal":
        assert float(res["f"]) == pytest.approx(12.0, rel=5e-3)
    else:
        assert float(res["f"]) == pytest.approx(12.0, abs=1e-9)
        np.testing.assert_allclose(u_q, 6.0 - 12.0 * q, atol=1e-8)
