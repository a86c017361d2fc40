"""Through capture (issue #25, items 2-3, first version): the grip closes at contact, the
joints servo-lock, and the stack is followed in MuJoCo (``ff_planner.sim.mujoco_plant``).

At the approach's contact time the tool is checked against the grasp point of MuJoCo's
target (its own torque-free motion since the start): position within
``position_tolerance_m`` and velocity within ``velocity_tolerance_mps``, else the capture
fails and says by how much. Inside that envelope the grip closes (a weld from the grasp
frame's link to the target at their present relative pose, ``MujocoPlant.close_grip``) and
the joint drives servo-lock: each brakes its joint's rate to zero as hard as its torque limit
allows, tau = clip(-K v, -tau_max, tau_max) with the full torque from ``BRAKE_RATE_RAD_S``
up (K as stiff as the 500 Hz drive stays stable with: at most half of H_j / dt, H_j the joint's
inertia in the gripped stack, ``MujocoPlant.joint_admittance``); a joint whose drive is at its
limit is back-driven, as real ones are.
``closing_time_s`` is the span after contact over which the grip's impulse and peak force
are counted (the weld acts at once).

Recorded over ``lock_time_s`` (world frame, SI; angles in degrees):
- capture: the impulse on the target |Δ(m_t v_t)| over the closing time (N s), the grip's
  peak force (N) and torque (N m);
- post-capture: the peak joint torque (N m); whether a joint was back-driven; the base's
  largest attitude change from contact (°); at the end, the angular momentum about the stack's
  centre of mass that its attitude control must absorb (N m s), the rate the locked stack
  turns at with it (that momentum over the stack's inertia, °/s) and the base's own rate; the time after contact from which
  every joint rate stays under ``SETTLED_RATE_RAD_S`` (s); the stack's inertia (kg m^2); the drift of the stack's
  momentum about the origin relative to the chaser's at contact (the pre-load, |L_t|; in-plane
  components for a planar chaser).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ff_planner.errors import SettingsError
from ff_planner.sim.mujoco_plant import MujocoPlant
from ff_planner.sim.plant import JointTrackingController

__all__ = ["CaptureSettings", "CaptureOutcome", "PostCapture", "through_capture", "SETTLED_RATE_RAD_S"]

SETTLED_RATE_RAD_S = 1e-3
"""Every joint rate below this for the rest of the run: the stack has settled, rad/s."""
BRAKE_RATE_RAD_S = 0.005
"""A locking drive applies its full torque against joint rates above this, rad/s."""


@dataclass(frozen=True)
class CaptureSettings:
    """The capture envelope and how long the locked stack is followed (module text)."""

    position_tolerance_m: float = 0.02
    velocity_tolerance_mps: float = 0.02
    closing_time_s: float = 0.2
    lock_time_s: float = 20.0

    def checked(self) -> CaptureSettings:
        for name, lo, hi in (("position_tolerance_m", 0.0, 1.0), ("velocity_tolerance_mps", 0.0, 1.0), ("closing_time_s", 0.0, 10.0)):
            value = getattr(self, name)
            if not (math.isfinite(value) and lo < value <= hi):
                raise SettingsError(f"capture: {name} must be in ({lo:g}, {hi:g}], got {value}")
        if not (math.isfinite(self.lock_time_s) and self.closing_time_s <= self.lock_time_s <= 600):
            raise SettingsError(f"capture: lock_time_s must be in [closing_time_s, 600] s, got {self.lock_time_s}")
        return self


@dataclass(frozen=True)
class CaptureOutcome:
    success: bool
    time_s: float
    position_error_m: float
    velocity_error_mps: float
    reason: str = ""
    impulse_ns: float = math.nan
    peak_force_n: float = math.nan
    peak_torque_nm: float = math.nan


@dataclass(frozen=True)
class PostCapture:
    stack_rate_deg_s: float
    """|L| / I of the locked stack about its centre of mass: the rate it turns at as one body."""
    base_rate_deg_s: float
    """The base's angular rate at the end (equal to the stack's once the joints have stopped)."""
    peak_joint_torque_nm: float
    joints_back_driven: bool
    base_attitude_excursion_deg: float
    momentum_to_absorb_nms: float
    stabilisation_time_s: float
    momentum_drift: float
    duration_s: float
    stack_inertia_kgm2: float
    """The locked stack's inertia about its centre of mass and the axis it should turn about
    (z for a planar chaser, else its angular momentum's), kg m^2: |L| / this is the rate a
    rigid stack turns at."""
    series: dict[str, list[float]]
    """At 10 Hz from contact: ``t`` (s after contact), ``stack_rate_deg_s`` (the base's),
    ``max_joint_rate_rad_s``, ``max_joint_torque_nm``."""


def through_capture(
    plant: MujocoPlant, controller: JointTrackingController, settings: CaptureSettings, dt: float
) -> tuple[CaptureOutcome, PostCapture | None]:
    """Close the grip at the plant's time if the tool is inside the envelope, then servo-lock
    for ``settings.lock_time_s`` at the controller period ``dt`` (module text)."""
    settings = settings.checked()
    chaser = plant.chaser
    tool, twist = plant.tool()
    g_pos, g_vel = plant.grasp_point()
    pos_err, vel_err = float(np.linalg.norm(tool.translation - g_pos)), float(np.linalg.norm(twist.linear - g_vel))
    t0 = plant.t
    if pos_err > settings.position_tolerance_m or vel_err > settings.velocity_tolerance_mps:
        why = (
            f"the tool is {1e3 * pos_err:.1f} mm and {1e3 * vel_err:.1f} mm/s from the grasp point at contact "
            f"(envelope {1e3 * settings.position_tolerance_m:g} mm, {1e3 * settings.velocity_tolerance_mps:g} mm/s)"
        )
        return CaptureOutcome(False, t0, pos_err, vel_err, why), None
    nb = chaser.nv_base
    limit = controller.tau_limit
    R0 = plant.base_placement().rotation
    h0, _, _ = plant.stack_momentum()
    rows = [0, 1, 5] if chaser.planar else list(range(6))
    # the momenta at stake: the chaser's (the pre-load, -L_t) or the stack's (the target's, naive)
    scale = max(float(np.linalg.norm(plant.momentum()[rows])), float(np.linalg.norm(h0[rows])), 1e-9)
    m_t = float(plant.target.body.mass) if plant.target is not None else math.nan
    p_target0 = m_t * plant.target_placement()[1].linear
    plant.close_grip()
    # the brakes: as stiff as the drive at its period stays stable with, on the joint's inertia
    # in the gripped stack (the target on the tool makes the wrist's far larger than the arm's)
    gain = np.minimum(limit / BRAKE_RATE_RAD_S, 0.5 / (np.maximum(plant.joint_admittance(), 1e-12) * dt))
    peak_f = peak_m = peak_tau = excursion = 0.0
    back_driven = False
    impulse = math.nan
    last_moving = t0
    steps = max(1, round(settings.lock_time_s / dt))
    series: dict[str, list[float]] = {"t": [], "stack_rate_deg_s": [], "max_joint_rate_rad_s": [], "max_joint_torque_nm": []}
    every = max(1, round(0.1 / dt))
    for k in range(steps):
        tau = np.clip(-gain * plant.v[nb:], -limit, limit)
        back_driven = back_driven or bool(np.any(np.abs(tau) >= limit * (1 - 1e-9)))
        peak_tau = max(peak_tau, float(np.max(np.abs(tau))))
        plant.step(tau, dt)
        f, m = plant.grip_force()
        if plant.t - t0 <= settings.closing_time_s + 1e-12:
            peak_f, peak_m = max(peak_f, f), max(peak_m, m)
            impulse = float(np.linalg.norm(m_t * plant.target_placement()[1].linear - p_target0))
        excursion = max(excursion, math.degrees(float(np.linalg.norm(pin.log3(R0.T @ plant.base_placement().rotation)))))
        rate = float(np.max(np.abs(plant.v[nb:])))
        if rate >= SETTLED_RATE_RAD_S:
            last_moving = plant.t
        if k % every == 0:
            base_rate = plant.v[2] if chaser.planar else float(np.linalg.norm(plant.v[3:6]))
            for key, value in zip(series, (plant.t - t0, math.degrees(abs(base_rate)), rate, float(np.max(np.abs(tau)))), strict=True):
                series[key].append(value)
        if not all(math.isfinite(x) for x in plant.v):
            raise SettingsError(f"capture: the simulation diverged {plant.t - t0:.3f} s after contact (step {k})")
    h1, centre, _ = plant.stack_momentum()
    L_about_centre = h1[3:] - np.cross(centre, h1[:3])
    axis = np.array([0.0, 0.0, 1.0])
    if not chaser.planar and float(np.linalg.norm(L_about_centre)) > 1e-9:
        axis = L_about_centre / np.linalg.norm(L_about_centre)
    base_rate = plant.v[3:6] if not chaser.planar else np.array([0.0, 0.0, plant.v[2]])
    outcome = CaptureOutcome(True, t0, pos_err, vel_err, "", impulse, peak_f, peak_m)
    inertia = float(axis @ plant.stack_inertia() @ axis)
    L_axis = float(np.linalg.norm(L_about_centre[2:] if chaser.planar else L_about_centre))
    post = PostCapture(
        stack_rate_deg_s=math.degrees(L_axis / inertia),
        base_rate_deg_s=math.degrees(float(np.linalg.norm(base_rate))),
        peak_joint_torque_nm=peak_tau,
        joints_back_driven=back_driven,
        base_attitude_excursion_deg=excursion,
        momentum_to_absorb_nms=L_axis,
        stabilisation_time_s=last_moving - t0,
        momentum_drift=float(np.linalg.norm((h1 - h0)[rows])) / scale,
        duration_s=plant.t - t0,
        stack_inertia_kgm2=inertia,
        series=series,
    )
    return outcome, post
