"""Delta-v accounting: the method's pre-loading against a synchronisation manoeuvre, in two
models. Every figure is the velocity change the chaser's thrusters impart, Delta v = J / m_c,
with J the total thruster impulse and m_c the chaser's mass; an impulse that changes an
angular momentum by dL through a thruster couple of lever arm r costs dL / r.

Paper model (reproduces the paper's 0.1 / 0.4016 m/s; both with r = 0.5 m):
    method   dv = |L_t| / (m_c r)            the pre-load of -L_t
    sync     dv = 2 I_c w_t / (m_c r)        spin the chaser's locked inertia at phi_0 up to the
                                             target's rate and, after capture, down again

Physical model (``method_mps``, ``sync_mps``; r = r_acs, half the base edge by default):
    method   dv = |L_t| / (m_c r_acs)        the pre-load; nothing is owed after contact: the
                                             chaser's momentum stays -L_t while free floating, so
                                             the captured stack has zero momentum
    sync     dv = w_t R                      start circling the target's centre of mass at the
                                             grasp distance R (holding the grasp feature still)
              + w_t^2 R T                    the centripetal acceleration, sustained over the
                                             approach T (the plan's t_f)
              + I_c w_t / (m_c r_acs)        spin the chaser up to the target's rate
              + (|L_t| + I_c w_t + mu R^2 w_t) / (m_c r_acs)
                                             de-tumble the captured stack: target, chaser spin
                                             and the circling's orbital momentum (reduced mass
                                             mu = m_c m_t / (m_c + m_t)); this also stops the
                                             circling
with I_c the chaser's locked inertia about its centre of mass along the spin axis.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

__all__ = ["DeltaV", "DeltaVModel", "delta_v", "sync_stack_momentum", "PAPER_R_ACS_M"]

PAPER_R_ACS_M = 0.5
"""The thruster lever arm that reproduces the paper's figures, m."""


@dataclass(frozen=True)
class DeltaVModel:
    """One model's two figures, m/s, and the lever arm it uses, m."""

    method_mps: float
    sync_mps: float
    r_acs_m: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DeltaVModel:
        return cls(**{f.name: float(data[f.name]) for f in fields(cls)})


@dataclass(frozen=True)
class DeltaV:
    """Both models and their inputs; ``method_mps``/``sync_mps`` are the physical ones."""

    method_mps: float
    sync_mps: float
    r_acs_m: float
    sync_radius_m: float
    chaser_inertia_kgm2: float
    """I_c at contact (physical model), kg m^2."""
    paper_model: DeltaVModel
    physical_model: DeltaVModel
    chaser_inertia_t0_kgm2: float = float("nan")
    """I_c at phi_0 (paper model), kg m^2."""
    approach_s: float = float("nan")
    """T, the approach duration, s."""

    def to_dict(self) -> dict[str, Any]:
        """The plan file's ``delta_v`` block."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["paper_model"] = self.paper_model.to_dict()
        out["physical_model"] = self.physical_model.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DeltaV:
        def num(key: str) -> float:
            value = data.get(key)
            return float("nan") if value is None else float(value)

        physical = DeltaVModel.from_dict(data["physical_model"]) if "physical_model" in data else DeltaVModel(
            num("method_mps"), num("sync_mps"), num("r_acs_m")
        )
        paper = DeltaVModel.from_dict(data["paper_model"]) if "paper_model" in data else DeltaVModel(
            float("nan"), float("nan"), PAPER_R_ACS_M
        )
        return cls(
            method_mps=num("method_mps"),
            sync_mps=num("sync_mps"),
            r_acs_m=num("r_acs_m"),
            sync_radius_m=num("sync_radius_m"),
            chaser_inertia_kgm2=num("chaser_inertia_kgm2"),
            paper_model=paper,
            physical_model=physical,
            chaser_inertia_t0_kgm2=num("chaser_inertia_t0_kgm2"),
            approach_s=num("approach_s"),
        )


def sync_stack_momentum(L_t: float, omega_t: float, chaser_mass: float, target_mass: float, chaser_inertia: float, sync_radius_m: float) -> float:
    """The angular momentum a synchronised capture leaves in the stack for the attitude control
    to absorb, N m s: |L_t| + I_c w_t + mu R^2 w_t (the target's, the chaser's spin at the
    target's rate, and the circling's orbital momentum; mu = m_c m_t / (m_c + m_t)).

    Args: |L_t| N m s; w_t rad/s; m_c, m_t kg; I_c kg m^2 (at contact, along the spin axis);
    R m (the chaser-to-target centre-of-mass distance at contact)."""
    mu = chaser_mass * target_mass / (chaser_mass + target_mass)
    return L_t + chaser_inertia * omega_t + mu * sync_radius_m**2 * omega_t


def delta_v(
    L_t: np.ndarray,
    omega_t: np.ndarray,
    chaser_mass: float,
    target_mass: float,
    chaser_inertia: float,
    chaser_inertia_t0: float,
    sync_radius_m: float,
    approach_s: float,
    r_acs_m: float = 1.0,
) -> DeltaV:
    """Both models' Delta v figures (m/s) for one capture; see the module text.

    Args:
        L_t: target angular momentum, N m s (world).
        omega_t: target angular velocity, rad/s (world).
        chaser_mass, target_mass: m_c, m_t, kg.
        chaser_inertia: I_c at contact, along the spin axis, kg m^2 (physical model).
        chaser_inertia_t0: I_c at phi_0, kg m^2 (paper model).
        sync_radius_m: R, the chaser-to-target centre-of-mass distance at contact, m.
        approach_s: T, the approach duration, s.
        r_acs_m: lever arm of the attitude thrusters' couple, m (physical model).
    """
    w = float(np.linalg.norm(omega_t))
    L = float(np.linalg.norm(L_t))
    paper = DeltaVModel(
        method_mps=L / (chaser_mass * PAPER_R_ACS_M),
        sync_mps=2 * chaser_inertia_t0 * w / (chaser_mass * PAPER_R_ACS_M),
        r_acs_m=PAPER_R_ACS_M,
    )
    R = sync_radius_m
    couple = chaser_mass * r_acs_m
    detumble = sync_stack_momentum(L, w, chaser_mass, target_mass, chaser_inertia, R)
    sync = w * R + w**2 * R * approach_s + chaser_inertia * w / couple + detumble / couple
    physical = DeltaVModel(method_mps=L / couple, sync_mps=sync, r_acs_m=r_acs_m)
    return DeltaV(
        method_mps=physical.method_mps,
        sync_mps=physical.sync_mps,
        r_acs_m=r_acs_m,
        sync_radius_m=R,
        chaser_inertia_kgm2=chaser_inertia,
        paper_model=paper,
        physical_model=physical,
        chaser_inertia_t0_kgm2=chaser_inertia_t0,
        approach_s=approach_s,
    )
