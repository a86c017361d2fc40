"""Through capture (issue #25, items 2-3): the grip closes at contact, the joints servo-lock,
then the base's reaction wheels stabilise the stack; all in MuJoCo (``ff_planner.sim.mujoco_plant``).

At the approach's contact time the tool is checked against the grasp point of MuJoCo's
target (its own torque-free motion since the start): position within
``position_tolerance_m`` and velocity within ``velocity_tolerance_mps``, else the capture
fails and says by how much. Inside that envelope the grip closes (a weld from the grasp
frame's link to the target at their present relative pose, ``MujocoPlant.close_grip``) and
the joint drives servo-lock: each brakes its joint's rate to zero as hard as its torque limit
allows, tau = clip(-K v, -tau_max, tau_max) with the full torque from ``BRAKE_RATE_RAD_S``
up (K as stiff as the drive at its period stays stable with: at most half of H_j / dt, H_j
the joint's inertia in the gripped stack, ``MujocoPlant.joint_admittance``); a joint whose
drive is at its limit is back-driven, as real ones are.
``closing_time_s`` is the span after contact over which the grip's impulse and peak force
are counted (the weld acts at once).

Recorded over ``lock_time_s`` (world frame, SI; angles in degrees):
- capture: the impulse on the target |Δ(m_t v_t)| over the closing time (N s), the grip's
  peak force (N) and torque (N m);
- post-capture: the peak joint torque (N m); whether a joint was back-driven; the base's
  largest attitude change from contact (°); at the end, the angular momentum about the stack's
  centre of mass that its attitude control must absorb (N m s), the rate the locked stack
  turns at with it (that momentum over the stack's inertia, °/s) and the base's own rate; the
  time after contact from which every joint rate stays under ``SETTLED_RATE_RAD_S`` (s); the
  stack's inertia (kg m^2); the drift of the stack's momentum about the origin relative to the
  larger of the chaser's and the stack's at contact (|L_t| for the method and for the naive
  approach alike; the components a planar chaser moves in).

**Attitude control** (``attitude_control``, after the lock): a reaction wheel on each base
axis, torque at most ``wheel_torque_nm`` and momentum at most ``wheel_momentum_nms`` each
(defaults 0.2 N m and 100 N m s: a large spacecraft wheel), brakes the locked stack's rate:
in the base frame tau_b = -clip(I_b w_b / ``WHEEL_TIME_CONSTANT_S``, +-tau_max) per axis, with
I_b the stack's inertia; the wheels store h_w' = -tau_b, and the base feels tau_b - w_b x h_w
(the wheels' gyroscopic torque), so stack and wheels conserve L_stack + R h_w together (that
sum's drift is recorded). It acts until the base and the stack as one body (its angular
momentum about its centre of mass through its inertia) turn slower than ``rest_rate_deg_s`` on
every axis (0.001 °/s), until a wheel saturates with rate left, or for ``acs_max_s`` at most.
Its control period is ``ACS_PERIOD_S``; the joints are then held where they are by ideal locks
(``MujocoPlant.lock_joints``), so the wheels turn the stack, not the arm, and the largest torque
a lock takes is recorded against the drives' limits.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ff_planner.errors import SettingsError
from ff_planner.sim.mujoco_plant import MujocoPlant, SimulationDiverged

__all__ = ["CaptureSettings", "CaptureOutcome", "PostCapture", "AttitudeControl", "CaptureRun", "through_capture", "SETTLED_RATE_RAD_S"]

SETTLED_RATE_RAD_S = 1e-3
"""Every joint rate below this for the rest of the run: the stack has settled, rad/s."""
BRAKE_RATE_RAD_S = 0.005
"""A locking drive applies its full torque against joint rates above this, rad/s."""
WHEEL_TIME_CONSTANT_S = 1.0
"""Below its torque limit the attitude control takes the stack's rate down with this time
constant, s."""
ACS_PERIOD_S = 0.01
"""The attitude control's (and the locked brakes') period, s."""


@dataclass(frozen=True)
class CaptureSettings:
    """The capture envelope, how long the locked stack is followed and its attitude control
    (module text)."""

    position_tolerance_m: float = 0.02
    velocity_tolerance_mps: float = 0.02
    closing_time_s: float = 0.2
    lock_time_s: float = 20.0
    attitude_control: bool = True
    wheel_torque_nm: float = 0.2
    wheel_momentum_nms: float = 100.0
    rest_rate_deg_s: float = 0.001
    acs_max_s: float = 600.0

    def checked(self) -> CaptureSettings:
        for name, lo, hi in (
            ("position_tolerance_m", 0.0, 1.0),
            ("velocity_tolerance_mps", 0.0, 1.0),
            ("closing_time_s", 0.0, 10.0),
            ("wheel_torque_nm", 0.0, 100.0),
            ("wheel_momentum_nms", 0.0, 1e4),
            ("rest_rate_deg_s", 0.0, 1.0),
            ("acs_max_s", 0.0, 3600.0),
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and lo < value <= hi):
                raise SettingsError(f"capture: {name} must be in ({lo:g}, {hi:g}], got {value}")
        if not (math.isfinite(self.lock_time_s) and self.closing_time_s <= self.lock_time_s <= 600):
            raise SettingsError(f"capture: lock_time_s must be in [closing_time_s, 600] s, got {self.lock_time_s}")
        if not isinstance(self.attitude_control, bool):
            raise SettingsError(f"capture: attitude_control must be true or false, got {self.attitude_control!r}")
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
class AttitudeControl:
    """What the reaction wheels did after the lock (module text; SI, world frame)."""

    wheel_torque_nm: float
    wheel_momentum_nms: float
    time_s: float | None
    """From the attitude control's start (``lock_time_s`` after contact) until the base turns
    slower than ``rest_rate_deg_s`` on every axis, s; None if it did not get there."""
    absorbed_nms: float
    """|R h_w| at the end: the angular momentum the wheels took from the stack, N m s."""
    peak_wheel_momentum_nms: float
    """The largest |h_w| of one wheel, N m s."""
    saturated: bool
    peak_lock_torque_nm: float
    """The largest torque a locked joint took while the wheels acted, N m."""
    lock_within_limits: bool
    """Each locked joint's largest torque within its drive's limit (the lock is ideal; a drive
    would have held)."""
    final_rate_deg_s: float
    momentum_drift: float
    """Drift of L_stack + R h_w (about the origin) over the control, relative to |L| at its start
    (or 1 N m s)."""
    reason: str
    """Empty if the stack came to rest, else why not."""
    series: dict[str, list[float]] = field(default_factory=dict)
    """At 1 Hz from its start: ``t`` (s), ``base_rate_deg_s``, ``wheel_momentum_nms`` (|h_w|), and
    the angular momenta about the origin along ``MujocoPlant.momentum_axis`` of the base, the
    arm, the target and the wheels (``L_base_nms``, ``L_arm_nms``, ``L_target_nms``,
    ``L_wheels_nms``; N m s)."""


@dataclass(frozen=True)
class PostCapture:
    stack_rate_deg_s: float
    """|L| / I of the locked stack about its centre of mass after ``lock_time_s``: the rate it
    turns at as one body."""
    base_rate_deg_s: float
    """The base's angular rate after ``lock_time_s`` (equal to the stack's once the joints have stopped)."""
    peak_joint_torque_nm: float
    joints_back_driven: bool
    base_attitude_excursion_deg: float
    momentum_to_absorb_nms: float
    joints_settled_s: float
    """After contact, from when every joint rate stays under ``SETTLED_RATE_RAD_S``, s."""
    stabilisation_time_s: float | None
    """After contact until the stack is at rest (every base rate under ``rest_rate_deg_s``):
    ``joints_settled_s`` if the lock alone left it so, else ``lock_time_s`` plus the attitude
    control's time; None if it did not come to rest."""
    momentum_drift: float
    duration_s: float
    stack_inertia_kgm2: float
    """The locked stack's inertia about its centre of mass and the axis it should turn about
    (z for a planar chaser, else its angular momentum's), kg m^2: |L| / this is the rate a
    rigid stack turns at."""
    series: dict[str, list[float]]
    """At 10 Hz from contact: ``t`` (s after contact), ``stack_rate_deg_s`` (the base's),
    ``max_joint_rate_rad_s``, ``max_joint_torque_nm``, and the angular momenta about the origin
    along ``MujocoPlant.momentum_axis`` of the base, the arm and the target (``L_base_nms``,
    ``L_arm_nms``, ``L_target_nms``; N m s)."""
    attitude_control: AttitudeControl | None = None


def _brake_gain(plant: MujocoPlant, tau_limit: np.ndarray, dt: float) -> np.ndarray:
    """The locking drives' gains (module text): as stiff as a drive at period ``dt`` stays
    stable with on the joint's inertia in the gripped stack (the target on the tool makes the
    wrist's far larger than the arm's), N m s / rad."""
    return np.minimum(tau_limit / BRAKE_RATE_RAD_S, 0.5 / (np.maximum(plant.joint_admittance(), 1e-12) * dt))


def _base_rate_body(plant: MujocoPlant) -> np.ndarray:
    """The base's angular velocity in its own frame, rad/s (z only for a planar chaser)."""
    return np.array([0.0, 0.0, plant.v[2]]) if plant.chaser.planar else np.array(plant.v[3:6])


class _Wheels:
    """The attitude control's state over its steps (module text)."""

    def __init__(self, plant: MujocoPlant, tau_limit: np.ndarray, settings: CaptureSettings) -> None:
        self.plant, self.tau_limit, self.settings = plant, tau_limit, settings
        # the locked joints hold their pose (MuJoCo joint equalities: a drive modelled as a servo
        # at this period is too soft for the target's inertia on the wrist, and the wheels' loop
        # rang on that 6-9 s mode); what they take is checked against the drives' limits
        plant.lock_joints()
        self.peak_lock = np.zeros(plant.chaser.n_arm)
        self.axes = [2] if plant.chaser.planar else [0, 1, 2]
        self.h_w = np.zeros(3)  # the wheels' momenta along the base's axes
        self.t0 = plant.t
        self.L0 = plant.stack_momentum()[0][3:]
        self.scale = max(float(np.linalg.norm(self.L0)), 1.0)
        self.drift = self.peak = 0.0
        self.saturated = False
        keys = ("t", "base_rate_deg_s", "wheel_momentum_nms", "L_base_nms", "L_arm_nms", "L_target_nms", "L_wheels_nms")
        self.series: dict[str, list[float]] = {k: [] for k in keys}
        self.k = 0
        self.reason = ""
        self.at_rest = False
        self.done = False

    def step(self) -> None:
        """One period: decide whether it is over, else brake the stack for ``ACS_PERIOD_S``."""
        plant, settings, axes = self.plant, self.settings, self.axes
        tau_max, h_max = settings.wheel_torque_nm, settings.wheel_momentum_nms
        R = plant.base_placement().rotation
        w = _base_rate_body(plant)
        if self.k % round(1.0 / ACS_PERIOD_S) == 0:
            parts = plant.body_momenta()
            axis = plant.momentum_axis()
            values: tuple[float, ...] = (plant.t - self.t0, math.degrees(float(np.linalg.norm(w))), float(np.linalg.norm(self.h_w)))
            values += tuple(float(axis @ parts[p]) for p in ("base", "arm", "target")) + (float(axis @ (R @ self.h_w)),)
            for key, value in zip(self.series, values, strict=True):
                self.series[key].append(value)
        inertia_world = plant.stack_inertia()
        _, _, rigid = plant.stack_state(inertia_world)
        rest = math.radians(settings.rest_rate_deg_s)
        if float(np.max(np.abs(w[axes]))) < rest and float(np.max(np.abs(rigid[axes]))) < rest:
            self.at_rest = self.done = True
            return
        if plant.t - self.t0 >= settings.acs_max_s - 1e-9:
            self.reason = f"still turning at {math.degrees(float(np.linalg.norm(w))):.3g} deg/s after acs_max_s = {settings.acs_max_s:g} s"
            self.done = True
            return
        inertia = R.T @ inertia_world @ R
        tau_b = np.zeros(3)
        tau_b[axes] = np.clip(-(inertia @ w)[axes] / WHEEL_TIME_CONSTANT_S, -tau_max, tau_max)
        # a wheel at its momentum limit cannot take more in its direction
        full = (np.abs(self.h_w) >= h_max * (1 - 1e-9)) & (np.sign(-tau_b) == np.sign(self.h_w))
        if np.any(full[axes]):
            self.saturated = True
            tau_b[full] = 0.0
            if np.all(tau_b[axes] == 0.0):
                left = float(np.linalg.norm((inertia @ w)[axes]))
                self.reason = f"the wheels saturate at {h_max:g} N m s with {left:.3g} N m s left in the stack"
                self.done = True
                return
        torque_world = R @ (tau_b - np.cross(w, self.h_w)) if not plant.chaser.planar else R @ tau_b
        try:
            plant.step(np.zeros(plant.chaser.n_arm), ACS_PERIOD_S, base_torque_world=torque_world)
        except SimulationDiverged as exc:
            raise SimulationDiverged(f"capture: {plant.t - self.t0:.3f} s into the attitude control (step {self.k}): {exc}") from exc
        self.peak_lock = np.maximum(self.peak_lock, np.abs(plant.lock_torques()))
        self.h_w[axes] = np.clip(self.h_w[axes] - tau_b[axes] * ACS_PERIOD_S, -h_max, h_max)
        self.peak = max(self.peak, float(np.max(np.abs(self.h_w))))
        L = plant.stack_momentum()[0][3:] + plant.base_placement().rotation @ self.h_w
        self.drift = max(self.drift, float(np.linalg.norm((L - self.L0)[axes])) / self.scale)
        self.k += 1

    def result(self) -> AttitudeControl:
        R = self.plant.base_placement().rotation
        return AttitudeControl(
            wheel_torque_nm=self.settings.wheel_torque_nm,
            wheel_momentum_nms=self.settings.wheel_momentum_nms,
            time_s=self.plant.t - self.t0 if self.at_rest else None,
            absorbed_nms=float(np.linalg.norm(R @ self.h_w)),
            peak_wheel_momentum_nms=self.peak,
            saturated=self.saturated,
            peak_lock_torque_nm=float(np.max(self.peak_lock)),
            lock_within_limits=bool(np.all(self.peak_lock <= self.tau_limit)),
            final_rate_deg_s=math.degrees(float(np.linalg.norm(_base_rate_body(self.plant)))),
            momentum_drift=self.drift,
            reason=self.reason,
            series=self.series,
        )


class CaptureRun:
    """Through capture one control period at a time (module text), for a caller that publishes
    the stack while it runs (``ff-planner-sim``); ``through_capture`` runs it to the end.

    On construction the tool is checked against the envelope and, inside it, the grip closes;
    ``outcome`` says which. Then ``step`` until ``done``; ``post_capture`` is the result (None
    if the grip did not close).

    Args:
        plant: the MuJoCo plant at contact, with its target.
        tau_limit: the joint drives' torque limits, N m.
        settings: the envelope, the lock and the attitude control.
        dt: the drives' period while locking, s.
    """

    def __init__(self, plant: MujocoPlant, tau_limit: np.ndarray, settings: CaptureSettings, dt: float) -> None:
        self.settings = settings = settings.checked()
        self.plant, self.dt = plant, dt
        self.limit = np.asarray(tau_limit, dtype=float)
        chaser = plant.chaser
        tool, twist = plant.tool()
        g_pos, g_vel = plant.grasp_point()
        pos_err, vel_err = float(np.linalg.norm(tool.translation - g_pos)), float(np.linalg.norm(twist.linear - g_vel))
        self.t0 = plant.t
        self._post: PostCapture | None = None
        self._wheels: _Wheels | None = None
        if pos_err > settings.position_tolerance_m or vel_err > settings.velocity_tolerance_mps:
            why = (
                f"the tool is {1e3 * pos_err:.1f} mm and {1e3 * vel_err:.1f} mm/s from the grasp point at contact "
                f"(envelope {1e3 * settings.position_tolerance_m:g} mm, {1e3 * settings.velocity_tolerance_mps:g} mm/s)"
            )
            self.outcome = CaptureOutcome(False, self.t0, pos_err, vel_err, why)
            self.done = True
            return
        self._errors = (pos_err, vel_err)
        self.R0 = plant.base_placement().rotation
        self.h0, _, _ = plant.stack_momentum()
        self.rows = [0, 1, 5] if chaser.planar else list(range(6))
        # the momenta at stake: the chaser's (the pre-load, -L_t) or the stack's (the target's, naive)
        self.scale = max(float(np.linalg.norm(plant.momentum()[self.rows])), float(np.linalg.norm(self.h0[self.rows])), 1e-9)
        self.m_t = float(plant.target.body.mass) if plant.target is not None else math.nan
        self.p_target0 = self.m_t * plant.target_placement()[1].linear
        plant.close_grip()
        self.gain = _brake_gain(plant, self.limit, dt)
        self.peak_f = self.peak_m = self.peak_tau = self.excursion = 0.0
        self.back_driven = False
        self.impulse = math.nan
        self.last_moving = self.t0
        self.steps = max(1, round(settings.lock_time_s / dt))
        self.k = 0
        keys = ("t", "stack_rate_deg_s", "max_joint_rate_rad_s", "max_joint_torque_nm", "L_base_nms", "L_arm_nms", "L_target_nms")
        self.series: dict[str, list[float]] = {k: [] for k in keys}
        self.outcome = CaptureOutcome(True, self.t0, pos_err, vel_err, "")
        self.done = False

    @property
    def phase(self) -> str:
        """``locking``, ``attitude control`` or ``done``."""
        return "done" if self.done else ("attitude control" if self._wheels is not None else "locking")

    def step(self) -> None:
        """One period of the phase in force (``dt`` while locking, ``ACS_PERIOD_S`` after)."""
        if self.done:
            return
        if self._wheels is not None:
            self._wheels.step()
            if self._wheels.done:
                self._finish()
            return
        plant, settings, nb = self.plant, self.settings, self.plant.chaser.nv_base
        tau = np.clip(-self.gain * plant.v[nb:], -self.limit, self.limit)
        self.back_driven = self.back_driven or bool(np.any(np.abs(tau) >= self.limit * (1 - 1e-9)))
        self.peak_tau = max(self.peak_tau, float(np.max(np.abs(tau))))
        try:
            plant.step(tau, self.dt)
        except SimulationDiverged as exc:
            raise SimulationDiverged(f"capture: {plant.t - self.t0:.3f} s after contact (step {self.k}): {exc}") from exc
        f, m = plant.grip_force()
        if plant.t - self.t0 <= settings.closing_time_s + 1e-12:
            self.peak_f, self.peak_m = max(self.peak_f, f), max(self.peak_m, m)
            self.impulse = float(np.linalg.norm(self.m_t * plant.target_placement()[1].linear - self.p_target0))
        self.excursion = max(self.excursion, math.degrees(float(np.linalg.norm(pin.log3(self.R0.T @ plant.base_placement().rotation)))))
        rate = float(np.max(np.abs(plant.v[nb:])))
        if rate >= SETTLED_RATE_RAD_S:
            self.last_moving = plant.t
        if self.k % max(1, round(0.1 / self.dt)) == 0:
            base_rate = plant.v[2] if plant.chaser.planar else float(np.linalg.norm(plant.v[3:6]))
            parts, axis = plant.body_momenta(), plant.momentum_axis()
            values = (plant.t - self.t0, math.degrees(abs(base_rate)), rate, float(np.max(np.abs(tau))))
            for key, value in zip(self.series, values + tuple(float(axis @ parts[p]) for p in ("base", "arm", "target")), strict=True):
                self.series[key].append(value)
        self.k += 1
        if self.k >= self.steps:
            self._end_lock()

    def _end_lock(self) -> None:
        """The lock's figures; the attitude control starts if it is on and the stack still turns."""
        plant = self.plant
        h1, centre, _ = plant.stack_momentum()
        L_about_centre = h1[3:] - np.cross(centre, h1[:3])
        axis = np.array([0.0, 0.0, 1.0])
        if not plant.chaser.planar and float(np.linalg.norm(L_about_centre)) > 1e-9:
            axis = L_about_centre / np.linalg.norm(L_about_centre)
        w_end = _base_rate_body(plant)
        self.outcome = CaptureOutcome(True, self.t0, *self._errors, "", self.impulse, self.peak_f, self.peak_m)
        inertia = float(axis @ plant.stack_inertia() @ axis)
        L_axis = float(np.linalg.norm(L_about_centre[2:] if plant.chaser.planar else L_about_centre))
        at_rest = float(np.max(np.abs(w_end))) < math.radians(self.settings.rest_rate_deg_s)
        self._post = PostCapture(
            stack_rate_deg_s=math.degrees(L_axis / inertia),
            base_rate_deg_s=math.degrees(float(np.linalg.norm(w_end))),
            peak_joint_torque_nm=self.peak_tau,
            joints_back_driven=self.back_driven,
            base_attitude_excursion_deg=self.excursion,
            momentum_to_absorb_nms=L_axis,
            joints_settled_s=self.last_moving - self.t0,
            stabilisation_time_s=(self.last_moving - self.t0) if at_rest else None,
            momentum_drift=float(np.linalg.norm((h1 - self.h0)[self.rows])) / self.scale,
            duration_s=plant.t - self.t0,
            stack_inertia_kgm2=inertia,
            series=self.series,
        )
        if self.settings.attitude_control and not at_rest:
            self._wheels = _Wheels(plant, self.limit, self.settings)
        else:
            self.done = True

    def _finish(self) -> None:
        assert self._post is not None and self._wheels is not None
        acs = self._wheels.result()
        stabilised = None if acs.time_s is None else self._post.duration_s + acs.time_s
        self._post = dataclasses.replace(self._post, stabilisation_time_s=stabilised, attitude_control=acs)
        self.done = True

    def post_capture(self) -> PostCapture | None:
        """The post-capture figures once ``done`` (None if the grip did not close)."""
        return self._post if self.done else None


def through_capture(plant: MujocoPlant, tau_limit: np.ndarray, settings: CaptureSettings, dt: float) -> tuple[CaptureOutcome, PostCapture | None]:
    """Close the grip at the plant's time if the tool is inside the envelope, servo-lock the
    joints (drives limited to ``tau_limit``, N m) for ``settings.lock_time_s`` at the period
    ``dt``, then stabilise the stack with the attitude control if it is on (module text)."""
    run = CaptureRun(plant, tau_limit, settings, dt)
    while not run.done:
        run.step()
    return run.outcome, run.post_capture()
