"""What a user asks the planner for, in core types (SI, world = the inertial planning frame).

* ``TargetEstimate``: a measured target state (a GNC estimate) at its own stamp, already
  validated and converted by the door it came through (``ff_planner.ros.validate``, a scenario
  file); ``state_at_start`` propagates it, torque-free, to the manoeuvre start.
* ``JointLimits``: the arm's position, rate and torque limits in force for one request.
* ``CaptureRequest``: one planning request: the target, the chaser's state at t_0, the time
  bounds, the Eq. 9 weights and the optional bounds. Scenario files become requests in
  ``ff_planner.scenario.request_from_scenario``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ff_planner.errors import RequestError
from ff_planner.model.robot import Chaser
from ff_planner.target import TargetBody, TargetMotion, TargetState

__all__ = ["MayerUnit", "TargetEstimate", "JointLimits", "CaptureRequest"]

MayerUnit = Literal["deg/s", "rad/s"]
"""Unit of |w_b(t_f)| in the Mayer term k1 |w_b(t_f)| of Eq. 9."""


@dataclass(frozen=True)
class TargetEstimate:
    """A validated estimate of the target's state at ``stamp_s``; every vector in the world.

    Attributes:
        stamp_s: the estimate's time on the receiver's clock, s.
        com_position: centre of mass, m.
        com_velocity: centre-of-mass velocity, m/s.
        orientation: unit quaternion (x, y, z, w), body -> world.
        angular_velocity: rad/s.
        age_s: the estimate's age when it was received, s (receiver clock).
        warnings: what the door corrected (e.g. a quaternion normalised).
    """

    stamp_s: float
    com_position: np.ndarray
    com_velocity: np.ndarray
    orientation: np.ndarray
    angular_velocity: np.ndarray
    age_s: float = 0.0
    warnings: tuple[str, ...] = ()

    def state_at_start(self, body: TargetBody, start_delay_s: float = 0.0) -> TargetState:
        """The target's state at the manoeuvre start ``stamp_s + start_delay_s``, labelled
        t = 0 of the plan: the estimate propagated torque-free (``TargetMotion``)."""
        state = TargetState(0.0, self.com_position, self.com_velocity, self.orientation, self.angular_velocity)
        if start_delay_s == 0.0:
            return state
        return TargetMotion(body, state).retimed(start_delay_s).state


@dataclass(frozen=True)
class JointLimits:
    """Arm limits, URDF joint order: positions (rad), rates (rad/s, symmetric), torques
    (N m, symmetric)."""

    q_lower: np.ndarray
    q_upper: np.ndarray
    v_limit: np.ndarray
    tau_limit: np.ndarray

    @classmethod
    def of_chaser(cls, chaser: Chaser) -> JointLimits:
        """The URDF's limits."""
        return cls(chaser.q_arm_lower, chaser.q_arm_upper, chaser.v_arm_limit, chaser.tau_arm_limit)


@dataclass(frozen=True)
class CaptureRequest:
    """One planning request, in core types (SI, world frame).

    ``target_state`` is the target's state at t = 0 if ``state_at_tf`` is false, else its
    state at contact (the planner then re-times it to the solution's t_f).
    """

    target_body: TargetBody
    target_state: TargetState
    state_at_tf: bool
    q0: np.ndarray
    """Chaser configuration at t_0 (Pinocchio q)."""
    tf_min_s: float
    tf_max_s: float
    kappa: tuple[float, float, float]
    """Eq. 9 weights (k1, k2, k3)."""
    kinetic_energy_max_j: float | None = None
    """Bound on the chaser's kinetic energy at t_f, J; None: no bound."""
    collision_margin_m: float = 0.05
    eq6: bool = True
    """Impose the paper's Eq. 6 at t_f."""
    mayer_omega_unit: MayerUnit = "deg/s"
    q_arm_lower: np.ndarray | None = None
    """Joint position limits, rad; None: the URDF's (also for the three below)."""
    q_arm_upper: np.ndarray | None = None
    v_arm_limit: np.ndarray | None = None
    """Joint rate limits, rad/s (symmetric)."""
    tau_limit: np.ndarray | None = None
    """Joint torque limits, N m (symmetric)."""
    sample_period_s: float = 0.01
    """The plan's samples are at most this far apart (and at least ``MIN_SAMPLES``), s."""
    v0: np.ndarray | None = None
    """Chaser generalized velocity at t_0 (Pinocchio v: the base twist in the base's LOCAL
    frame, then the arm's joint rates), e.g. the measured state propagated to the start
    (``ff_planner.chaser_state``); the plan conserves its momentum A(q0) v0. None: the
    assumed chaser of the paper, arm at rest and the base pre-loaded with -L_t (Eq. 12)."""
    tf_guess_s: float | None = None
    """First t_f guess of the cold pipeline (clipped to the bounds), s; None: the geometric
    mean of ``tf_min_s`` and ``tf_max_s`` (``ff_planner.planner.default_tf_guess``). The
    problem has several local optima, and the guess can pick which one is found."""

    def checked(self) -> CaptureRequest:
        """This request, if its numbers are within the bounds of ``ff_planner.request_schema``
        (the scenario reader's, the CLI's and the node's parameters'), t_f_min <= t_f_max and
        the guess within them (it is clipped to them); else RequestError naming the field."""
        from ff_planner.request_schema import check

        def refuse(name: str, reason: str) -> RequestError:
            return RequestError(f"request: {name} {reason}")

        for where, name, value in (
            ("tf_min_s", "tf_min_s", self.tf_min_s),
            ("tf_max_s", "tf_max_s", self.tf_max_s),
            ("collision_margin_m", "collision_margin_m", self.collision_margin_m),
            ("sample_period_s", "sample_period_s", self.sample_period_s),
            ("target_body.mass", "mass", self.target_body.mass),
            ("target_body.feature_radius", "feature_radius_m", self.target_body.feature_radius),
        ):
            reason = check(name, value)
            if reason is not None:
                raise refuse(where, reason)
        for k, value in enumerate(self.kappa):
            reason = check("kappa", value)
            if reason is not None:
                raise refuse(f"kappa[{k}]", reason)
        if self.kinetic_energy_max_j is not None:
            reason = check("kinetic_energy_max_j", self.kinetic_energy_max_j)
            if reason is not None:
                raise refuse("kinetic_energy_max_j", reason + " (None: no bound)")
        if not self.tf_min_s <= self.tf_max_s:  # equal: a fixed t_f (a tracking re-plan with tf_band_s 0)
            raise refuse("tf_max_s", f"must be >= tf_min_s ({self.tf_min_s:g}), got {self.tf_max_s:g}")
        if self.tf_guess_s is not None:
            reason = check("tf_guess_s", self.tf_guess_s)
            if reason is not None:
                raise refuse("tf_guess_s", reason)
        return self

    @property
    def target_motion(self) -> TargetMotion:
        """The target's motion from the given state (at t = 0, or at t_f: see ``state_at_tf``)."""
        return TargetMotion(self.target_body, self.target_state)

    def limits(self, chaser: Chaser) -> JointLimits:
        """The limits in force for this request: the request's where given, else the URDF's."""

        def pick(value: np.ndarray | None, default: np.ndarray) -> np.ndarray:
            return default if value is None else np.asarray(value, dtype=float)

        urdf = JointLimits.of_chaser(chaser)
        return JointLimits(
            pick(self.q_arm_lower, urdf.q_lower),
            pick(self.q_arm_upper, urdf.q_upper),
            pick(self.v_arm_limit, urdf.v_limit),
            pick(self.tau_limit, urdf.tau_limit),
        )
