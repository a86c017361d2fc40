"""Tracking: a re-plan that joins the trajectory being executed (issue #10, item 3).

While a plan executes (its t = 0 at clock time ``start_s``), a new estimate of the target and
a new measurement of the chaser arrive. The re-plan joins the executing trajectory at a
clock time t_j in the future (the request time plus a latency allowance):

* **Start state.** The arm at t_j is the executing trajectory's (q_ref(t_j), v_ref(t_j)):
  positions and rates are continuous at the join by construction (the controller follows
  the executing trajectory until t_j). The base is the measured one, propagated from its
  stamp to t_j with the arm on the executing motion and the base on conservation of the
  measured momentum A(q) v (``ff_planner.chaser_state.propagate``). The re-plan conserves
  that momentum (``CaptureRequest.v0``).
* **Shrinking horizon.** Contact stays near the executing plan's contact time t_c: t_f is free
  within [t_c - t_j - band, t_c - t_j + band] (``tf_band_s``), never below
  ``min_horizon_s / 2``, and no re-plan is made once t_c - t_j < ``min_horizon_s``.
* **Warm start.** Step 2 starts from the executing plan's rest (``Plan.tail``).
* **Schedule.** A re-plan may be begun while the newest trajectory sent has not started yet
  (it joins the one before at its start): the arm follows the ``Schedule`` (each trajectory
  from its start on), and the re-plan joins the newest one, at or after its start.

Times are on one clock (the node's, or the simulator's), s; the plan's own times start at 0.
The join's error (``join_jump``) is what a user checks: |q_new(0) - q_ref(t_j)| and
|v_new(0) - v_ref(t_j)| over the joints.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ff_planner.chaser_state import ArmMotion, ChaserState, propagate
from ff_planner.errors import RequestError
from ff_planner.model.robot import Chaser
from ff_planner.plan import Plan
from ff_planner.request import CaptureRequest
from ff_planner.request_schema import field as request_field
from ff_planner.target import TargetState

TF_BOUNDS = request_field("tf_max_s")
"""The request's t_f bounds ([0.01, 3600] s): a join's band is kept within them."""

__all__ = ["Executing", "Schedule", "TrackingSettings", "Join", "join_request", "join_jump", "JOIN_TOLERANCE_S"]

JOIN_TOLERANCE_S = 1e-9
"""Clock rounding allowed at a join (a controller switches at t_j give or take this), s."""


@dataclass(frozen=True)
class Executing:
    """A trajectory being executed: ``plan`` with its t = 0 at clock time ``start_s``."""

    plan: Plan
    start_s: float

    @property
    def end_s(self) -> float:
        """The planned contact time on the clock, s."""
        return self.start_s + self.plan.tf

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_ref [rad], v_ref [rad/s], tau_ff [N m]) of the arm at clock time t. Before the
        start and after the end: the first or last point held at rest, no torque."""
        p = self.plan
        local = t - self.start_s
        n = p.q_arm.shape[1]
        if local < -JOIN_TOLERANCE_S:
            return p.q_arm[0], np.zeros(n), np.zeros(n)
        if local > p.tf:
            return p.q_arm[-1], np.zeros(n), np.zeros(n)
        # from the join on (a switch at t_j +- rounding): the plan itself, so the switch keeps
        # the reference's rate and torque, not the hold's zeros
        q, v, _, tau = p.arm_at(np.array([min(max(local, 0.0), p.tf)]))
        return q[0], v[0], tau[0]


@dataclass(frozen=True)
class Schedule:
    """The trajectories a controller has been sent, oldest first: each takes over from the one
    before at its own start (as joint_trajectory_controller does with a trajectory stamped in
    the future). A re-plan begun before the newest one starts must see the arm on the older
    one until then: ``at`` is the newest trajectory whose start has come."""

    entries: tuple[Executing, ...]

    def __post_init__(self) -> None:
        if not self.entries:
            raise RequestError("a schedule holds at least one trajectory")

    @property
    def latest(self) -> Executing:
        return self.entries[-1]

    @property
    def start_s(self) -> float:
        return self.entries[0].start_s

    @property
    def end_s(self) -> float:
        return self.latest.end_s

    @property
    def plan(self) -> Plan:
        return self.latest.plan

    def active(self, t: float) -> Executing:
        """The trajectory the controller follows at clock time t."""
        for e in reversed(self.entries):
            if e.start_s <= t + JOIN_TOLERANCE_S:
                return e
        return self.entries[0]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.active(t).at(t)

    def arm_from(self, t0: float) -> ArmMotion:
        """The arm's motion from clock time ``t0`` on, across the take-overs (for ``propagate``)."""

        def arm(tau: float) -> tuple[np.ndarray, np.ndarray]:
            q, v, _ = self.at(t0 + tau)
            return q, v

        return arm

    def then(self, nxt: Executing, now_s: float) -> Schedule:
        """This schedule with ``nxt`` taking over at its start; trajectories that a later one
        replaced before ``now_s`` are dropped (the controller has left them)."""
        keep = [e for k, e in enumerate(self.entries) if k + 1 >= len(self.entries) or self.entries[k + 1].start_s > now_s]
        return Schedule((*keep, nxt))


@dataclass(frozen=True)
class TrackingSettings:
    """The shrinking horizon (module text)."""

    tf_band_s: float = 0.5
    """The contact time may move by at most this much per re-plan, s."""
    min_horizon_s: float = 1.0
    """No re-plan joins later than this before contact, s (measured on the Vega case: a plan
    requested 1.3 s before contact, 0.5 s horizon, was infeasible after an 18 s cold retry)."""

    def checked(self) -> TrackingSettings:
        if not (math.isfinite(self.tf_band_s) and 0 <= self.tf_band_s <= 60):
            raise RequestError(f"tracking t_f band must be in [0, 60] s, got {self.tf_band_s}")
        if not (math.isfinite(self.min_horizon_s) and 0.05 <= self.min_horizon_s <= 600):
            raise RequestError(f"tracking minimum horizon must be in [0.05, 600] s, got {self.min_horizon_s}")
        return self


@dataclass(frozen=True)
class Join:
    """A joining re-plan's request and its warm start."""

    request: CaptureRequest
    warm_start: Plan
    t_join_s: float
    start: ChaserState
    """The chaser at the join: the executing arm, the measured base propagated."""


def join_request(
    chaser: Chaser,
    base: CaptureRequest,
    executing: Executing | Schedule,
    measured: ChaserState,
    t_join_s: float,
    target_state: TargetState,
    settings: TrackingSettings,
) -> Join:
    """The re-plan joining ``executing`` at clock time ``t_join_s`` (module text).

    Args:
        base: the request's limits, weights and target body (its start and t_f are replaced).
        measured: the chaser measured at ``measured.stamp_s`` <= ``t_join_s``.
        target_state: the target estimate propagated to ``t_join_s``.
    Raises:
        RequestError: the join is too close to contact, after it, or before the measurement.
    """
    settings = settings.checked()
    schedule = executing if isinstance(executing, Schedule) else Schedule((executing,))
    if not math.isfinite(t_join_s):
        raise RequestError(f"join time must be finite, got {t_join_s}")
    remaining = schedule.end_s - t_join_s
    if remaining < settings.min_horizon_s:
        raise RequestError(
            f"no re-plan: contact is {remaining:.3f} s after the join at {t_join_s:.3f} s, less than the minimum horizon {settings.min_horizon_s} s"
        )
    if t_join_s < schedule.latest.start_s:
        raise RequestError(f"join at {t_join_s:.3f} s is before the newest trajectory starts ({schedule.latest.start_s:.3f} s)")
    lead = t_join_s - measured.stamp_s
    if lead < 0:
        raise RequestError(f"the measured chaser state ({measured.stamp_s:.3f} s) is later than the join ({t_join_s:.3f} s)")
    # the momentum is the measured A(q) v; the arm moves as the executing trajectory has it
    # (the controller's job), so at the join it is exactly q_ref(t_j), v_ref(t_j)
    start = propagate(chaser, measured, lead, schedule.arm_from(measured.stamp_s))
    request = dataclasses.replace(
        base,
        target_state=target_state,
        state_at_tf=False,
        q0=start.q,
        v0=start.v,
        # within the request's t_f bounds (``request_schema``), which ``CaptureRequest.checked`` holds
        tf_min_s=max(0.5 * settings.min_horizon_s, remaining - settings.tf_band_s, TF_BOUNDS.lo),
        tf_max_s=min(remaining + settings.tf_band_s, TF_BOUNDS.hi),
        tf_guess_s=remaining,
    )
    latest = schedule.latest
    return Join(request, latest.plan.tail(t_join_s - latest.start_s), t_join_s, start)


def join_jump(plan: Plan, executing: Executing | Schedule, t_join_s: float) -> tuple[float, float]:
    """(max |q_new(0) - q_ref(t_j)| [rad], max |v_new(0) - v_ref(t_j)| [rad/s]) over the joints."""
    q_r, v_r, _ = executing.at(t_join_s)
    return float(np.max(np.abs(plan.q_arm[0] - q_r))), float(np.max(np.abs(plan.v_arm[0] - v_r)))
