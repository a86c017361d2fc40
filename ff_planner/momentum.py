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

from ff_planner.errors import SettingsError
from ff_planner.model.robot import Chaser
from ff_planner.target import TargetMotion

__all__ = [
    "MomentumSplit",
    "momentum_split",
    "preload_base_velocity",
    "momentum_to_balance",
    "PRELOAD_REFERENCES",
    "DEFAULT_PRELOAD_REFERENCE",
]

PRELOAD_REFERENCES = ("stack", "origin")
"""The point the target's angular momentum is taken about when the chaser is pre-loaded with
its opposite (``momentum_to_balance``): the centre of mass of the stack the capture makes
(the default, issue #25 item 6), or the inertial origin (Eq. 12 read literally)."""
DEFAULT_PRELOAD_REFERENCE = "stack"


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


def momentum_to_balance(chaser: Chaser, q: np.ndarray, motion: TargetMotion, reference: str = DEFAULT_PRELOAD_REFERENCE) -> np.ndarray:
    """The target's angular momentum the chaser's pre-load cancels (it carries the opposite,
    with P = 0), N m s, world frame.

    - ``origin``: about the inertial origin, L_t = h + c_t x m_t v_t (Eq. 12 as written; h the
      target's spin momentum about its centre of mass c_t).
    - ``stack`` (default): about the centre of mass c_s of the chaser and target together,
      L_t - c_s x m_t v_t = h + (M_c / M) (c_t - c_c) x m_t v_t, with c_c the chaser's centre
      of mass at ``q``, M_c its mass and M = M_c + m_t.

    Why ``stack``: after the capture the stack moves with the total linear momentum m_t v_t
    (the chaser's is 0), and what turns it is its angular momentum about its own centre of
    mass, L_total - c_s x m_t v_t. With the ``origin`` pre-load L_total = 0 and the stack keeps
    -c_s x m_t v_t (for the paper's S/C target drifting 3 cm/s along y, 5.06 N m s, 10 % of |L_t|);
    with ``stack`` it keeps none. c_s x m_t v_t does not change while the target drifts and
    the chaser (P = 0) stays where it is, so the instant it is evaluated at does not matter;
    for a target that does not drift both are h.

    Args:
        chaser: the chaser; q: its configuration at the instant of ``motion``'s state.
        motion: the target's motion (its state's centre of mass, velocity and spin).
        reference: one of ``PRELOAD_REFERENCES``.

    Raises:
        SettingsError: an unknown ``reference``.
    """
    if reference not in PRELOAD_REFERENCES:
        raise SettingsError(f"preload_reference must be one of {list(PRELOAD_REFERENCES)}, got {reference!r}")
    L_origin = np.asarray(motion.angular_momentum(), dtype=float)
    if reference == "origin":
        return L_origin
    m_t = float(motion.body.mass)
    M_c = float(chaser.total_mass)
    c_c = np.array(pin.centerOfMass(chaser.model, chaser.model.createData(), np.asarray(q, dtype=float)))
    c_t = np.asarray(motion.state.com_position, dtype=float)
    c_s = (M_c * c_c + m_t * c_t) / (M_c + m_t)
    return L_origin - np.cross(c_s, m_t * np.asarray(motion.state.com_velocity, dtype=float))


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
