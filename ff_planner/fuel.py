"""Delta-v accounting: the method's pre-loading against a standard synchronisation manoeuvre.

Both are expressed as the velocity change the chaser's thrusters impart, Delta v = J / m_c,
with J the total thruster impulse, m_c the chaser's mass and r_acs the lever arm of the
attitude thrusters' couple (default: half the base's edge, 1 m for the paper's 2 m cube).

Method (Jankovic & Kirchner): the ACS pre-loads the base with -L_t before the arm moves;
a couple of lever arm r_acs needs the impulse |L_t| / r_acs:

    dv_method = |L_t| / (m_c r_acs)

Nothing is owed after contact: the chaser's momentum is -L_t throughout (free floating), so
the captured stack has zero total momentum whatever the split L_b / L_bm at contact.

Synchronisation at the same grasp distance: the chaser holds the grasp feature still in its
own frame before the arm moves, i.e. it turns with the target (rate w_t) and its centre of
mass circles the target's at radius R (their distance at contact). Starting and stopping the
circling costs 2 w_t R; spinning the chaser up and, after capture, the stack down costs
2 I_c w_t / (m_c r_acs) with I_c the chaser's locked inertia about its centre of mass along
the spin axis:

    dv_sync = 2 w_t R + 2 I_c w_t / (m_c r_acs)

The paper reports 0.1 m/s against 0.4016 m/s without stating its assumptions (lever arm,
distance, which legs are counted); see the README's reproduction report for ours.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

__all__ = ["DeltaV", "delta_v"]


@dataclass(frozen=True)
class DeltaV:
    """Both Delta v figures (m/s) and the inputs they were computed from."""

    method_mps: float
    sync_mps: float
    r_acs_m: float
    sync_radius_m: float
    chaser_inertia_kgm2: float

    def to_dict(self) -> dict[str, float]:
        """The plan file's ``delta_v`` block."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DeltaV:
        return cls(**{f.name: float(data[f.name]) for f in fields(cls)})


def delta_v(
    L_t: np.ndarray,
    omega_t: np.ndarray,
    chaser_mass: float,
    chaser_inertia: float,
    sync_radius_m: float,
    r_acs_m: float = 1.0,
) -> DeltaV:
    """Both Delta v figures (m/s) for one capture; see the module docstring for the formulas.

    Args:
        L_t: target angular momentum, N m s (world).
        omega_t: target angular velocity, rad/s (world).
        chaser_mass: m_c, kg.
        chaser_inertia: I_c, the chaser's locked inertia about its centre of mass along the
            spin axis, kg m^2.
        sync_radius_m: R, the chaser-to-target centre-of-mass distance at contact, m.
        r_acs_m: lever arm of the attitude thrusters' couple, m.
    """
    w = float(np.linalg.norm(omega_t))
    method = float(np.linalg.norm(L_t)) / (chaser_mass * r_acs_m)
    sync = 2 * w * sync_radius_m + 2 * chaser_inertia * w / (chaser_mass * r_acs_m)
    return DeltaV(
        method_mps=method,
        sync_mps=sync,
        r_acs_m=r_acs_m,
        sync_radius_m=sync_radius_m,
        chaser_inertia_kgm2=chaser_inertia,
    )
