"""Trapezoidal collocation on a uniform grid.

x_{k+1} - x_k = (h t_f / 2) (f_k + f_{k+1}),  int g dt = t_f sum_k (h / 2)(g_k + g_{k+1}),
h = 1 / (N - 1); piecewise-linear interpolation. Second order; sparse.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ff_planner.transcription.base import Transcription

__all__ = ["Trapezoidal"]


class Trapezoidal(Transcription):
    name = "trapezoidal"

    @property
    def tau(self) -> np.ndarray:
        return np.linspace(0.0, 1.0, self.nodes)

    @property
    def between_nodes(self) -> np.ndarray:
        return np.zeros(0)  # the piecewise-linear interpolant stays within node bounds

    def defects(self, X: ca.MX, F: ca.MX, tf: ca.MX) -> ca.MX:
        h = 1.0 / (self.nodes - 1)
        return X[:, 1:] - X[:, :-1] - (0.5 * h * tf) * (F[:, 1:] + F[:, :-1])

    def integral(self, g: ca.MX, tf: ca.MX) -> ca.MX:
        h = 1.0 / (self.nodes - 1)
        return tf * 0.5 * h * (ca.sum2(g[:, 1:]) + ca.sum2(g[:, :-1]))

    def interpolation_matrix(self, tau_query: np.ndarray) -> np.ndarray:
        tau = self.tau
        W = np.zeros((len(tau_query), self.nodes))
        for i, t in enumerate(np.clip(tau_query, 0.0, 1.0)):
            k = min(int(np.searchsorted(tau, t, side="right")) - 1, self.nodes - 2)
            a = (t - tau[k]) / (tau[k + 1] - tau[k])
            W[i, k], W[i, k + 1] = 1.0 - a, a
        return W
