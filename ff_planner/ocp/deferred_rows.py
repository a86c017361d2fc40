"""Between-node bounds checked after a solve instead of imposed as NLP rows (``TranscribedNLP``
with ``deferred_rows``).

A global polynomial (Chebyshev-Lobatto) can overshoot between its nodes, so its NLP bounds the
interpolant at three points of every interval (``Transcription.between_nodes``): the arm's
joints and rates, x_arm(tau_m) = X_arm W_m^T within [x_lower, x_upper], and the torques,
u(tau_m) = U W_u^T within [-u_limit, u_limit]. These rows are linear but dense (each couples
all N nodes of one state component) and, on a 24-node step 2, 828 of its 1126 rows: they
double the size of IPOPT's KKT system and the cost of each iteration (measured on the node's
stretched approach at D = 140 s, 2026-12-24: 48 ms an iteration with them, 22 ms without).

Deferred, the NLP is solved without them, and the interpolant is then checked at the same
points (``BetweenNodeRows.violation``, numpy, microseconds). Where it stays within its bounds,
the solution is one of the NLP with the rows too (they are inactive: adding them changes
nothing). Where it crosses one by more than the solver's tolerance, the NLP with the rows is
solved from the same guess, as it would have been without the deferral. Worth it where the
rows are seldom active: a stretched approach, slow and smooth (``settings.stretch_key``); on
the paper's 7.2 s approach one is active (the solution without them crosses a joint bound by
3.4 mrad between two nodes and is another local optimum), so short approaches keep them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["DEFERRED_BLOCKS", "BetweenNodeRows"]

DEFERRED_BLOCKS = ("mid_arm", "mid_tau")
"""The row blocks a deferred NLP leaves out (the last of g: ``TranscribedNLP``'s order)."""


class BetweenNodeRows:
    """The between-node rows of one transcription, evaluated numerically.

    ``Wm``, ``Wu``: the state and control interpolation matrices at the between-node times
    (n_mid x N); ``arm``: the rows of x that are the arm's (joints, then rates); ``slices``: where
    ``mid_arm`` and ``mid_tau`` sit in the full NLP's g."""

    def __init__(self, Wm: np.ndarray, Wu: np.ndarray, arm: slice, slices: dict[str, slice]) -> None:
        self.Wm, self.Wu, self.arm = np.asarray(Wm, dtype=float), np.asarray(Wu, dtype=float), arm
        self.slices = {name: slices[name] for name in DEFERRED_BLOCKS}
        self.start = min(s.start for s in self.slices.values())

    def values(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The rows (``mid_arm`` then ``mid_tau``, as the full NLP orders them: vec of
        X_arm W_m^T and of U W_u^T)."""
        return np.concatenate([(X[self.arm, :] @ self.Wm.T).ravel(order="F"), (U @ self.Wu.T).ravel(order="F")])

    def violation(self, values: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> float:
        """How far ``values`` leave their bounds (``lbg``/``ubg`` of the full NLP), 0 if not."""
        lo, hi = lbg[self.start :], ubg[self.start :]
        return float(max(0.0, np.max(lo - values, initial=0.0), np.max(values - hi, initial=0.0)))

    @staticmethod
    def core(blocks: Sequence[tuple[str, object]]) -> list[tuple[str, object]]:
        """``blocks`` without the deferred ones; they must be the last (module text)."""
        names = [name for name, _ in blocks]
        kept = [b for b in blocks if b[0] not in DEFERRED_BLOCKS]
        if names[: len(kept)] != [name for name, _ in kept]:
            raise AssertionError(f"the deferred rows {DEFERRED_BLOCKS} must be the last blocks, got {names}")
        return kept
