"""Multi-segment (hp) Legendre-Gauss-Radau collocation (flipped: each segment's collocation
points include its end, not its start), in the manner of GPOPS-II.

[0, 1] in normalised time is cut into K segments [tau_k, tau_{k+1}] of length h_k; segment k
has n_k collocation points r_i, the roots of P_{n_k - 1}(s) - P_{n_k}(s) on (-1, 1] (the last
is s = 1), mapped by tau = tau_k + h_k (s + 1) / 2. Node 0 is t_0; the nodes of segment k are
its start (the previous segment's last point) and its n_k collocation points, so there are
N = 1 + sum_k n_k nodes and the segments share their end points.

  states     x is a polynomial of degree n_k on each segment, through its start and its
             collocation points (continuous at the joins);
  defects    sum_j D_k[i, j] x_j = (t_f h_k / 2) f(x_i, u_i) at every collocation point i
             (D_k the n_k x (n_k + 1) barycentric differentiation matrix on the n_k + 1 support
             points s = -1, r_1 .. r_n): one defect per node but node 0, whose state is given;
  controls   u is a polynomial of degree n_k - 1 on each segment, through the collocation
             points only (so it may jump at a join, as the optimal control of a segment
             collocated at its own points); the control stored at node 0 is tied to segment
             0's polynomial extrapolated to t_0 (``control_equalities``);
  quadrature int_0^t_f g dt = t_f sum_k (h_k / 2) sum_i w_i g(r_i), Radau weights w (exact
             to degree 2 n_k - 2).

Radau collocation is the standard for direct transcription (Garg et al., Automatica 46,
2010): unlike Lobatto points shared between segments, it is neither over-determined at the
joins nor leaves a control the cost cannot see. The NLP is block-sparse (each defect couples
one segment's nodes), and low-degree segments follow active bounds without a global
polynomial's ringing between nodes. Segments get as equal a share of the N - 1 collocation
points as possible, K = ceil((N - 1) / ``degree``), lengths proportional to their share.

Status: experimental, not the default. On the paper cases its step 2 solves in 0.5-1.6 s
(21-41 nodes), but the solution's joint rates and torques alternate from node to node on the
rate-limited arcs, and the open-loop re-simulation then misses the grasp by 0.4-2.4 cm
(S/C) and 0.7-1.6 mm (Vega); the single 30-node Chebyshev segment re-simulates to 1e-8 m.
The scheme itself is exact on smooth problems (test/test_transcriptions.py). The chatter is a
near-degenerate direction of the capture NLP (the rate-limited arc fixes the states, the
alternating controls cost almost nothing extra); a small torque-rate penalty
(``PlannerSettings.control_smoothing = 1e-5``) damps it but does not make 31 nodes enough:
measured there, the S/C case missed by 3.9 mm and Vega's angular rate by 0.13 deg/s; the
service's refinement (31 -> 47 -> 60 nodes) then gave verified plans, re-simulated to 0.07 and
0.12 mm, in 3.6-4.2 s of solve (``make bench``), slower than the paper's 30-node segment.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre

from ff_planner.errors import SettingsError
from ff_planner.transcription.chebyshev_lobatto import differentiation_matrix
from ff_planner.transcription.segments import SegmentedCollocation, Segments, barycentric_of, lagrange_row

__all__ = ["HPRadau", "DEFAULT_DEGREE", "radau_points", "radau_weights"]

DEFAULT_DEGREE = 4
"""Collocation points per segment, at most (the state polynomial's degree)."""


def radau_points(n: int) -> np.ndarray:
    """The n flipped Legendre-Gauss-Radau points on (-1, 1], increasing, the last = 1."""
    if n == 1:
        return np.array([1.0])
    c = np.zeros(n + 1)
    c[n - 1], c[n] = 1.0, -1.0  # P_{n-1} - P_n vanishes at s = 1 and at n - 1 interior points
    r = np.sort(np.real(legendre.legroots(c)))
    r[-1] = 1.0
    return r


def radau_weights(r: np.ndarray) -> np.ndarray:
    """Quadrature weights on the points r: exact for polynomials up to degree len(r) - 1 by
    construction (moment equations), 2 len(r) - 2 because r are Radau points."""
    n = len(r)
    V = np.vander(r, n, increasing=True).T
    moments = np.array([(1.0 - (-1.0) ** (k + 1)) / (k + 1) for k in range(n)])
    return np.linalg.solve(V, moments)


class HPRadau(SegmentedCollocation):
    name = "hp_radau"

    def __init__(self, nodes: int, degree: int = DEFAULT_DEGREE) -> None:
        super().__init__(nodes)
        if degree < 1:
            raise SettingsError(f"hp_radau: points per segment must be at least 1, got {degree}")
        points = nodes - 1
        self.segments = Segments.even(points, degree)
        first = self.segment_first_node
        tau = np.zeros(nodes)
        D = np.zeros((points, nodes))
        scale = np.zeros(points)
        weights = np.zeros(nodes)
        self._segments: list[dict[str, np.ndarray]] = []
        for seg, n in enumerate(self.segments.sizes):
            a, h = self.segment_bounds[seg], self.segment_bounds[seg + 1] - self.segment_bounds[seg]
            r = radau_points(n)
            support = np.concatenate([[-1.0], r])
            b = barycentric_of(support)
            idx = first[seg] + np.arange(n + 1)
            tau[idx[1:]] = a + 0.5 * h * (r + 1.0)
            D[np.ix_(idx[1:] - 1, idx)] = differentiation_matrix(support, b)[1:]
            scale[idx[1:] - 1] = 0.5 * h
            weights[idx[1:]] = 0.5 * h * radau_weights(r)
            self._segments.append({"support": support, "b": b, "r": r, "b_r": barycentric_of(r)})
        tau[-1] = 1.0
        self._tau = tau
        self.D = D
        """(N - 1) x N: row i - 1 gives the derivative (in segment s) at node i."""
        self.scale = scale
        """h_k / 2 of the segment collocating node i (row i - 1)."""
        self.weights = weights
        """int_0^1 g dtau ~ sum_j weights_j g_j (zero at node 0 and at no other node)."""
        self._defect_nodes = np.arange(1, nodes)  # one defect per node but node 0

    @property
    def segment_points(self) -> list[int]:
        """Collocation points of each segment."""
        return list(self.segments.sizes)

    def interpolation_matrix(self, tau_query: np.ndarray) -> np.ndarray:
        return self._segment_interpolation(tau_query, controls=False)

    def control_interpolation_matrix(self, tau_query: np.ndarray) -> np.ndarray:
        return self._segment_interpolation(tau_query, controls=True)

    def _segment_interpolation(self, tau_query: np.ndarray, *, controls: bool) -> np.ndarray:
        """W for states (each segment's polynomial through its start and its collocation
        points) or controls (through its collocation points only)."""
        tq = np.clip(np.asarray(tau_query, dtype=float), 0.0, 1.0)
        W = np.zeros((len(tq), self.nodes))
        points, weights, skip = ("r", "b_r", 1) if controls else ("support", "b", 0)
        for i, t in enumerate(tq):
            seg = self.segments.of(t)
            data = self._segments[seg]
            first = self.segment_first_node[seg] + skip
            W[i, first : first + len(data[points])] = lagrange_row(data[points], data[weights], self.segments.local(seg, t))
        return W

    def control_equalities(self) -> np.ndarray:
        # u_0 = segment 0's control polynomial at its start: row (e_0 - W(0)) u = 0
        row = -self.control_interpolation_matrix(np.array([0.0]))
        row[0, 0] += 1.0
        return row
