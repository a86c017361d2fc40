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
