"""Multi-segment (hp) Chebyshev-Lobatto collocation: the paper's step-2 scheme, cut into K
segments that share their end points.

[0, 1] in normalised time is cut into K segments [tau_k, tau_{k+1}] of length h_k; segment k
carries n_k + 1 Chebyshev-Lobatto points s_i in [-1, 1], mapped by tau = tau_k + h_k (s + 1) / 2.
A segment's last point is the next one's first, so there are N = 1 + sum_k n_k nodes.

  states     x is a polynomial of degree n_k on each segment, through its n_k + 1 nodes
             (continuous at the joins);
  defects    sum_j D_k[i, j] x_j = (t_f h_k / 2) f(x_i, u_i) at every node of every segment
             (D_k the Chebyshev-Lobatto differentiation matrix): a join node has one defect
             from each of its two segments, so the state's derivative is continuous there,
             as it is everywhere for the single segment (K = 1 is ``chebyshev_lobatto``);
  controls   u is a polynomial of degree n_k on each segment through the same nodes, one
             value per node (continuous at the joins);
  quadrature int_0^t_f g dt = t_f sum_k (h_k / 2) sum_i w_i g_i, Clenshaw-Curtis weights w.

Why: the single segment's differentiation matrix couples every node with every other, and so
do the bounds between nodes interpolated from all of them; IPOPT's KKT system is then dense
and its factorisation is most of step 2's time (docs/core_study.md). Here each defect and
each between-node bound touches one segment's nodes, and the KKT system is block-banded.

Status: experimental, not the default (measured 2026-12-24, docs/core_study.md, "Ninth
step"). An iteration of step 2 costs 15-18 ms instead of the single segment's 30-40 ms, but
it needs as many or more of them (53 and 66 against 53 and 38) and lands on optima up to 0.7 %
dearer; on
the paper's S/C case its plan does not verify even refined to 60 nodes (the re-simulated wrist
rate 0.3 % over its limit at t = 0.18 s, where a rate bound is active), and the 3D case takes
longer than the single segment.
"""

from __future__ import annotations

import numpy as np

from ff_planner.errors import SettingsError
from ff_planner.transcription.chebyshev_lobatto import (
    barycentric_weights,
    chebyshev_lobatto_points,
    clenshaw_curtis_weights,
    differentiation_matrix,
)
from ff_planner.transcription.segments import SegmentedCollocation, Segments, lagrange_row

__all__ = ["HPChebyshev", "DEFAULT_SEGMENT_INTERVALS"]

DEFAULT_SEGMENT_INTERVALS = 7
"""Intervals per segment, at most (n_k: the state polynomial's degree)."""


class HPChebyshev(SegmentedCollocation):
    name = "hp_chebyshev"

    def __init__(self, nodes: int, degree: int = DEFAULT_SEGMENT_INTERVALS) -> None:
        super().__init__(nodes)
        if degree < 2:
            raise SettingsError(f"hp_chebyshev: intervals per segment must be at least 2, got {degree}")
        self.segments = Segments.even(nodes - 1, degree)
        if min(self.segments.sizes) < 2:
            raise SettingsError(f"hp_chebyshev: {nodes} nodes make segments of fewer than 2 intervals")
        first = self.segment_first_node
        tau = np.zeros(nodes)
        rows: list[np.ndarray] = []
        scale: list[float] = []
        defect_nodes: list[int] = []
        weights = np.zeros(nodes)
        self._segments: list[dict[str, np.ndarray]] = []
        for seg, n in enumerate(self.segments.sizes):
            a, h = self.segment_bounds[seg], self.segment_bounds[seg + 1] - self.segment_bounds[seg]
            s, b = chebyshev_lobatto_points(n + 1), barycentric_weights(n + 1)
            idx = first[seg] + np.arange(n + 1)
            tau[idx] = a + 0.5 * h * (s + 1.0)
            D = differentiation_matrix(s, b)
            for i in range(n + 1):
                row = np.zeros(nodes)
                row[idx] = D[i]
                rows.append(row)
                scale.append(0.5 * h)
                defect_nodes.append(int(idx[i]))
            weights[idx] += 0.5 * h * clenshaw_curtis_weights(n + 1)
            self._segments.append({"s": s, "b": b})
        tau[0], tau[-1] = 0.0, 1.0
        self._tau = tau
        self.D = np.array(rows)
        """(sum_k (n_k + 1)) x N: row r gives the derivative (in segment s) at ``defect_nodes[r]``."""
        self.scale = np.array(scale)
        """h_k / 2 of the segment of defect r."""
        self._defect_nodes = np.array(defect_nodes)
        self.weights = weights
        """int_0^1 g dtau ~ sum_j weights_j g_j."""

    @property
    def segment_intervals(self) -> list[int]:
        """Intervals of each segment (its polynomial's degree)."""
        return list(self.segments.sizes)

    def interpolation_matrix(self, tau_query: np.ndarray) -> np.ndarray:
        """Each segment's barycentric Lagrange polynomial through its nodes."""
        tq = np.clip(np.asarray(tau_query, dtype=float).ravel(), 0.0, 1.0)
        W = np.zeros((len(tq), self.nodes))
        for i, t in enumerate(tq):
            seg = self.segments.of(t)
            data, first = self._segments[seg], self.segment_first_node[seg]
            W[i, first : first + len(data["s"])] = lagrange_row(data["s"], data["b"], self.segments.local(seg, t))
        return W
