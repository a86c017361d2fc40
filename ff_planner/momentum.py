"""Angular momentum of the chaser and its split into base, arm and linear parts.

Jankovic & Kirchner, Eq. 4-5 (after Dimitrov): about the inertial origin,

    L = H~_b w_b + H~_bm dphi + r_g x P = L_b + L_bm + L_p

with H~_b, H~_bm Dimitrov's modified inertias, r_g the centre of mass of the whole chaser and
P its linear momentum. These are the angular rows of Pinocchio's centroidal momentum matrix
A_g (``ccrba``; momentum about the centre of mass, world-aligned axes): the base columns give
L_b (A_g's angular rows do not depend on the base's linear velocity, since a uniform
translation carries no angular momentum about the centre of mass), the arm columns give L_bm,
and L_p = r_g x P with P the linear rows of A_g v. All vectors are in N m s (P in N s),
world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ff_planner.model.robot import Chaser

__all__ = ["MomentumSplit", "momentum_split", "preload_base_velocity"]


@dataclass(frozen=True)
class MomentumSplit:
    """The split of Eq. 5 at one state. World frame, about the inertial origin."""

    L_b: np.ndarray
    """Base partial angular momentum H~_b w_b, N m s."""
    L_bm: np.ndarray
    """Manipulator partial angular momentum H~_bm dphi, N m s."""
    L_p: np.ndarray
    """Linear-momentum term r_g x P, N m s."""
    P: np.ndarray
    """Linear momentum of the chaser, N s."""
    com: np.ndarray
    """Centre of mass of the chaser r_g, m."""

    @property
    def L(self) -> np.ndarray:
        """Total angular momentum L = L_b + L_bm + L_p, N m s."""
        return self.L_b + self.L_bm + self.L_p


def momentum_split(chaser: Chaser, q: np.ndarray, v: np.ndarray, data: pin.Data | None = None) -> MomentumSplit:
    """Eq. 4-5 at state (q, v) with numeric Pinocchio (``ccrba``). ``data``: a
    ``chaser.model.createData()`` to work in (a loop over samples passes its own: creating one
    costs ~20 times the ``ccrba``)."""
    if data is None:
        data = chaser.model.createData()
    Ag = pin.ccrba(chaser.model, data, q, v)
    nb = chaser.nv_base
    angular = Ag[3:6]
    P = np.array(data.hg.linear)
    c = np.array(data.com[0])
    L_p = np.array([c[1] * P[2] - c[2] * P[1], c[2] * P[0] - c[0] * P[2], c[0] * P[1] - c[1] * P[0]])  # r_g x P
    return MomentumSplit(L_b=angular[:, :nb] @ v[:nb], L_bm=angular[:, nb:] @ v[nb:], L_p=L_p, P=P, com=c)


def preload_base_velocity(chaser: Chaser, q: np.ndarray, L_target: np.ndarray) -> np.ndarray:
    """Base velocity of the paper's Eq. 12: arm at rest, L_b = -L_t and zero linear momentum.

    Solves A_g[:, base] v_b = (0, -L_t) (for a planar root, on the rows that the plane
    keeps: x, y linear and z angular).

    Args:
        chaser: the chaser.
        q: configuration at t_0.
        L_target: the target's angular momentum L_t, N m s, world frame.

    Returns:
        the full generalized velocity v (base part set, arm part zero), LOCAL base frame.
    """
    data = chaser.model.createData()
    Ag = pin.computeCentroidalMap(chaser.model, data, q)
    nb = chaser.nv_base
    rhs = np.concatenate([np.zeros(3), -np.asarray(L_target, dtype=float)])
    rows = chaser.momentum_rows
    v = np.zeros(chaser.model.nv)
    v[:nb] = np.linalg.solve(Ag[np.ix_(rows, range(nb))], rhs[rows])
    return v
