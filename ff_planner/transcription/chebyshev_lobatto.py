"""Single-segment Chebyshev-Lobatto (pseudospectral) collocation, the paper's step 2.

Nodes s_j = -cos(pi j / (N - 1)) on [-1, 1], tau = (s + 1) / 2. With the barycentric weights
b_j = (-1)^j delta_j (delta = 1/2 at both ends) the differentiation matrix is
  D_ij = (b_j / b_i) / (s_i - s_j) for i != j,  D_ii = -sum_{j != i} D_ij,
and the defects are written D X^T = (t_f / 2) F^T (not divided by t_f). Quadrature uses
Clenshaw-Curtis weights w: int_0^t_f g dt = (t_f / 2) sum_j w_j g_j. Values between nodes come
from barycentric Lagrange interpolation with the same weights b.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ff_planner.transcription.base import Transcription

__all__ = ["ChebyshevLobatto", "clenshaw_curtis_weights", "differentiation_matrix"]


def chebyshev_lobatto_points(n: int) -> np.ndarray:
    """s_j = -cos(pi j / (n - 1)), j = 0 .. n-1, increasing on [-1, 1]."""
    return -np.cos(np.pi * np.arange(n) / (n - 1))


def barycentric_weights(n: int) -> np.ndarray:
    b = (-1.0) ** np.arange(n)
    b[0] *= 0.5
    b[-1] *= 0.5
    return b


def differentiation_matrix(s: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Barycentric differentiation matrix on points s with weights b (negative-sum trick)."""
    diff = s[:, None] - s[None, :]
    np.fill_diagonal(diff, 1.0)
    D = (b[None, :] / b[:, None]) / diff
    np.fill_diagonal(D, 0.0)
    np.fill_diagonal(D, -D.sum(axis=1))
    return D


def clenshaw_curtis_weights(n: int) -> np.ndarray:
    """Weights w with int_{-1}^{1} g(s) ds ~ sum_j w_j g(s_j) on Chebyshev-Lobatto points.

    Exact for polynomials of degree n - 1 (Waldvogel's closed form; symmetric in j).
    """
    N = n - 1
    theta = np.pi * np.arange(n) / N
    w = np.zeros(n)
    v = np.ones(N - 1)
    if N % 2 == 0:
        w[0] = w[N] = 1.0 / (N * N - 1)
        for k in range(1, N // 2):
            v -= 2.0 * np.cos(2 * k * theta[1:N]) / (4 * k * k - 1)
        v -= np.cos(N * theta[1:N]) / (N * N - 1)
    else:
        w[0] = w[N] = 1.0 / (N * N)
        for k in range(1, (N - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * theta[1:N]) / (4 * k * k - 1)
    w[1:N] = 2.0 * v / N
    return w


class ChebyshevLobatto(Transcription):
    name = "chebyshev_lobatto"

    def __init__(self, nodes: int) -> None:
        super().__init__(nodes)
        self._s = chebyshev_lobatto_points(nodes)
        self._b = barycentric_weights(nodes)
        self.D = differentiation_matrix(self._s, self._b)
        self.weights = clenshaw_curtis_weights(nodes)

    @property
    def tau(self) -> np.ndarray:
        return 0.5 * (self._s + 1.0)

    def defects(self, X: ca.MX, F: ca.MX, tf: ca.MX) -> ca.MX:
        # (D X^T)^T = X D^T; keep t_f multiplying F rather than dividing the derivative by it.
        return X @ ca.DM(self.D.T) - (0.5 * tf) * F

    def integral(self, g: ca.MX, tf: ca.MX) -> ca.MX:
        return 0.5 * tf * (g @ ca.DM(self.weights))

    def interpolation_matrix(self, tau_query: np.ndarray) -> np.ndarray:
        # the barycentric formula, row i: (b_j / (s_i - s_j)) / sum_k b_k / (s_i - s_k), and
        # the unit row of node j where s_i is node j (all rows at once)
        s_query = 2.0 * np.clip(np.asarray(tau_query, dtype=float).ravel(), 0.0, 1.0) - 1.0
        d = s_query[:, None] - self._s[None, :]
        at_node = np.abs(d) < 1e-14
        on = at_node.any(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = self._b[None, :] / np.where(at_node, 1.0, d)
            W = terms / terms.sum(axis=1, keepdims=True)
        if on.any():
            first = np.argmax(at_node[on], axis=1)
            W[on] = 0.0
            W[np.flatnonzero(on), first] = 1.0
        return W
