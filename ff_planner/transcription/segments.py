"""What the multi-segment (hp) transcriptions share: [0, 1] cut into segments of nearly equal
shares, the segment a time falls in, barycentric Lagrange weights on a segment's points, and
block-sparse defects and quadrature (``SegmentedCollocation``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ff_planner.transcription.base import Transcription

__all__ = ["Segments", "SegmentedCollocation", "barycentric_of", "lagrange_row"]


@dataclass(frozen=True)
class Segments:
    """[0, 1] in normalised time cut into K segments, segment k holding ``sizes[k]`` of the N - 1
    steps between nodes (intervals, or collocation points) and a length proportional to them."""

    sizes: tuple[int, ...]
    first: np.ndarray
    """Node index of each segment's start (the previous segment's last node), and N - 1 at the end."""
    bounds: np.ndarray
    """Normalised time of each segment's start, and 1 at the end."""

    @classmethod
    def even(cls, steps: int, most: int) -> Segments:
        """``steps`` in K = ceil(steps / most) segments as equal as possible (the first ones one
        longer), none longer than ``most``."""
        k = math.ceil(steps / most)
        base, extra = divmod(steps, k)
        sizes = tuple(base + (1 if i < extra else 0) for i in range(k))
        first = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        return cls(sizes, first, first / steps)

    def of(self, t: float) -> int:
        """The segment normalised time ``t`` falls in (the last one for t = 1)."""
        return min(int(np.searchsorted(self.bounds, t, side="right")) - 1, len(self.sizes) - 1)

    def local(self, seg: int, t: float) -> float:
        """``t`` in segment ``seg``'s own coordinate s in [-1, 1]."""
        a, b = self.bounds[seg], self.bounds[seg + 1]
        return 2.0 * (t - a) / (b - a) - 1.0


def barycentric_of(points: np.ndarray) -> np.ndarray:
    """Barycentric weights b_j = 1 / prod_{k != j} (s_j - s_k) of any distinct points."""
    diff = points[:, None] - points[None, :]
    np.fill_diagonal(diff, 1.0)
    return 1.0 / diff.prod(axis=1)


def lagrange_row(points: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Barycentric Lagrange weights of the value at s from values at ``points`` (weights ``b``):
    (b_j / (s - s_j)) / sum_k b_k / (s - s_k), or the unit row of the point s falls on."""
    d = s - points
    hit = np.flatnonzero(np.abs(d) < 1e-14)
    if hit.size:
        row = np.zeros(len(points))
        row[hit[0]] = 1.0
        return row
    terms = b / d
    return terms / terms.sum()


class SegmentedCollocation(Transcription):
    """Collocation whose defect r reads sum_j D[r, j] x_j = t_f scale_r f(x_i, u_i) at node
    i = ``defect_nodes[r]`` (D block-sparse: a row touches one segment's nodes) and whose
    quadrature is int_0^t_f g dt = t_f sum_j weights_j g_j. A subclass sets ``segments``,
    ``_tau``, ``D``, ``scale``, ``weights`` and ``_defect_nodes``."""

    segments: Segments
    _tau: np.ndarray
    D: np.ndarray
    scale: np.ndarray
    weights: np.ndarray
    _defect_nodes: np.ndarray

    @property
    def segment_first_node(self) -> np.ndarray:
        """Node index of each segment's start, and N - 1 at the end (``Segments.first``)."""
        return self.segments.first

    @property
    def segment_bounds(self) -> np.ndarray:
        """Normalised time of each segment's start, and 1 at the end (``Segments.bounds``)."""
        return self.segments.bounds

    @property
    def tau(self) -> np.ndarray:
        return self._tau

    @property
    def defect_nodes(self) -> np.ndarray:
        return self._defect_nodes

    def defects(self, X: ca.MX, F: ca.MX, tf: ca.MX) -> ca.MX:
        rows = len(self._defect_nodes)
        pick = np.zeros((self.nodes, rows))  # F's column of each defect, times its scale
        pick[self._defect_nodes, np.arange(rows)] = self.scale
        return X @ ca.sparsify(ca.DM(self.D.T)) - tf * (F @ ca.sparsify(ca.DM(pick)))

    def integral(self, g: ca.MX, tf: ca.MX) -> ca.MX:
        return tf * (g @ ca.DM(self.weights))
