"""The numeric bounds of one solve (``NLPBounds``) and the arrays IPOPT takes from them, shared by
the transcribed and the shooting NLPs (w = (vec X, vec U, t_f), rows named by their slices).

Decision bounds: the first node fixed to x0, the others within [x_lower, x_upper] (rad, rad/s,
the base's pose free), torques within +-u_limit (N m), t_f within [tf_min, tf_max] (s). Row
bounds: the defects and the grasp rows are equalities, the alignment row >= 0, Eq. 6 (if
imposed) <= (0, -``EQ6_EPS``), the kinetic energy <= its bound (J), clearances >= 0, and the
between-node rows (if any) within the same joint, rate and torque bounds as the nodes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ff_planner.ocp.problem import EQ6_EPS

__all__ = ["NLPBounds", "decision_bounds", "row_bounds"]


@dataclass(frozen=True)
class NLPBounds:
    """Numeric bounds of one solve."""

    x0: np.ndarray
    x_lower: np.ndarray
    x_upper: np.ndarray
    u_limit: np.ndarray
    tf_min: float
    tf_max: float
    kinetic_energy_max: float  # J, inf to disable
    eq6: bool
    full_grasp: bool = False
    """Impose the full (SE(3)) grasp rows (``TargetBody.grasp_match`` ``full``, 3D only)."""


def decision_bounds(b: NLPBounds, nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """(lbw, ubw) of w = (vec X, vec U, t_f) on ``nodes`` nodes."""
    lx = np.tile(b.x_lower[:, None], (1, nodes))
    ux = np.tile(b.x_upper[:, None], (1, nodes))
    lx[:, 0] = ux[:, 0] = b.x0
    lbw = np.concatenate([lx.ravel(order="F"), np.tile(-b.u_limit, nodes), [b.tf_min]])
    ubw = np.concatenate([ux.ravel(order="F"), np.tile(b.u_limit, nodes), [b.tf_max]])
    return lbw, ubw


def row_bounds(b: NLPBounds, ng: int, slices: Mapping[str, slice], n_mid: int = 0, arm: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(lbg, ubg) of the ``ng`` rows named by ``slices``; ``n_mid`` between-node points of the
    state rows ``arm`` (``mid_arm``) and of the torques (``mid_tau``)."""
    lbg, ubg = np.zeros(ng), np.zeros(ng)
    s = slices
    ubg[s["alignment"]] = np.inf
    if b.full_grasp:
        ubg[s["full_alignment"]] = np.inf
    else:  # free rows: IPOPT gives them no multiplier
        lbg[s["grasp_full"]], ubg[s["grasp_full"]] = -np.inf, np.inf
        lbg[s["full_alignment"]], ubg[s["full_alignment"]] = -np.inf, np.inf
    if b.eq6:
        lbg[s["eq6"]] = -np.inf
        ubg[s["eq6"]] = [0.0, -EQ6_EPS]
    else:
        lbg[s["eq6"]], ubg[s["eq6"]] = -np.inf, np.inf
    lbg[s["kinetic_energy"]] = -np.inf
    ubg[s["kinetic_energy"]] = b.kinetic_energy_max
    ubg[s["clearance"]] = np.inf
    if n_mid:
        if arm is None:
            raise ValueError("between-node rows need the arm's state rows")
        lbg[s["mid_arm"]] = np.tile(b.x_lower[arm], n_mid)
        ubg[s["mid_arm"]] = np.tile(b.x_upper[arm], n_mid)
        lbg[s["mid_tau"]] = np.tile(-b.u_limit, n_mid)
        ubg[s["mid_tau"]] = np.tile(b.u_limit, n_mid)
    return lbg, ubg
