"""A capture in closed loop: noisy estimates in, plans, a tracking controller, a true plant.

The run (simulation time t, s; the plant's and the target's clock):

1. **Truth.** The scenario is planned once without errors (the nominal plan); the target's
   true motion is that plan's (its state at the nominal start is the truth at t = 0).
2. **Start.** The GNC pre-loads the base from its first estimate (t = 0), with the planner's
   model: v0 = Eq. 12 for the estimated L_t. The plant starts there, the arm held at rest.
3. **First plan**, requested at t = 0 on the first estimate and the measured chaser state.
   It starts at ``latency_s``: the chaser is propagated to then (arm held, base on momentum
   conservation, ``ff_planner.chaser_state``) and so is the estimate (torque-free).
4. **Tracking** (``tracking_rate_hz`` > 0): every 1 / rate s a new plan is requested from
   the latest estimate and the measured state. It joins the executing trajectory at
   t_j = t_request + ``latency_s``: its first state is the executing reference at t_j (the
   chaser propagated there along it), so positions and rates are continuous at the join;
   the contact time is kept (t_f free within +-``tf_band_s`` of the executing contact time:
   a shrinking horizon); step 2 is warm-started from the executing plan's rest. A plan that
   does not come back ``solved`` is dropped and the executing one goes on. No plan is
   requested once contact is less than ``min_horizon_s`` after its join.
   ``tracking_rate_hz`` = 0 is open loop: the first plan is executed to the end.
5. **Contact** at the executing plan's end: the grasp frame of the plant against the true
   grasp feature: position, velocity and approach-axis errors.

Solve time: the plant waits while the planner solves; a plan takes effect ``latency_s``
after its request whatever its wall time. Each plan's wall time is recorded, with whether it
exceeded ``latency_s`` (``late``): on a slower machine such a plan could not have been used.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ff_planner.chaser_state import ChaserState, propagate
from ff_planner.errors import FFPlannerError, SettingsError
from ff_planner.momentum import PRELOAD_REFERENCES, momentum_to_balance, preload_base_velocity
from ff_planner.plan import Plan
from ff_planner.request import CaptureRequest, TargetEstimate
from ff_planner.service import PlanningService
from ff_planner.sim.capture import CaptureOutcome, CaptureSettings, PostCapture, through_capture
from ff_planner.sim.mujoco_plant import MujocoPlant
from ff_planner.sim.noise import EstimateErrors, Estimator, NoiseModel
from ff_planner.sim.plant import ControllerGains, JointTrackingController, Plant
from ff_planner.target import TargetMotion
from ff_planner.tracking import JOIN_TOLERANCE_S, Executing, TrackingSettings, join_jump, join_request
from ff_planner.verify import TOOL_AXIS

__all__ = ["SimSettings", "Replan", "Contact", "SimResult", "simulate", "SCHEMA", "ENGINES"]

SCHEMA = "ff_planner.sim/2"
"""The result files' schema: /2 since 2026-12-24 (post_capture.stabilisation_time_s is contact to
rest, wheels included; /1 had the joints' settling there, now joints_settled_s)."""
ENGINES = ("pinocchio", "mujoco")
"""The physics engines of the true plant (``SimSettings.engine``)."""
APPROACHES = ("method", "naive")
"""How the chaser approaches (``SimSettings.approach``)."""


@dataclass(frozen=True)
class SimSettings:
    """How the loop runs (the module text)."""

    tracking_rate_hz: float = 2.0
    latency_s: float = 0.3
    """A plan starts this long after it was requested, s."""
    tf_band_s: float = 0.5
    """Tracking: the contact time may move by at most this much per re-plan, s."""
    min_horizon_s: float = 1.0
    """No re-plan joins later than this before contact, s (measured on the Vega case: a plan
    requested 1.3 s before contact, 0.5 s horizon, was infeasible after an 18 s cold retry)."""
    controller_rate_hz: float = 500.0
    bandwidth_hz: float = 2.0
    """The joint controller's bandwidth (critically damped), Hz."""
    controller_law: str = "inertia_weighted"
    """``inertia_weighted`` or ``diagonal`` (``ff_planner.sim.plant``)."""
    record_rate_hz: float = 50.0
    torque_headroom: float = 0.0
    """The plans keep their torques within (1 - this) of the drives' limits, leaving the rest
    to the controller's feedback (0: the plans may use the full limits)."""
    engine: str = "pinocchio"
    """The true plant's physics engine (``ENGINES``): ``pinocchio`` (``ff_planner.sim.plant``,
    the planner's library) or ``mujoco`` (``ff_planner.sim.mujoco_plant``: MuJoCo reads the
    URDF and integrates on its own, a cross-check of both)."""
    through_capture: bool = False
    """Go on past contact (``mujoco`` only): the grip closes if the tool is inside
    ``capture``'s envelope, the joints servo-lock, the stack is followed
    (``ff_planner.sim.capture``)."""
    capture: CaptureSettings = field(default_factory=CaptureSettings)
    approach: str = "method"
    """``APPROACHES``: ``method`` (the paper's: the base pre-loaded with -L_t, the Bolza
    objective, Eq. 6) or ``naive`` (the baseline of issue #25: the chaser at rest, no pre-load,
    the torques alone minimised, kappa = (0, 0, 1), no Eq. 6)."""

    preload_reference: str = "stack"
    """``momentum.PRELOAD_REFERENCES``: the GNC pre-loads the chaser with the opposite of the
    target's estimated angular momentum about the stack's centre of mass (``stack``, the
    planner's choice) or about the inertial origin (``origin``, Eq. 12 as written; differs for
    a drifting target only)."""

    def checked(self) -> SimSettings:
        if not (math.isfinite(self.tracking_rate_hz) and 0 <= self.tracking_rate_hz <= 50):
            raise SettingsError(f"tracking rate must be in [0, 50] Hz, got {self.tracking_rate_hz}")
        if not (math.isfinite(self.latency_s) and 0 < self.latency_s <= 10):
            raise SettingsError(f"latency must be in (0, 10] s, got {self.latency_s}")
        if self.tracking_rate_hz > 0 and self.latency_s >= 1 / self.tracking_rate_hz:
            raise SettingsError(f"latency {self.latency_s} s must be shorter than the re-plan period {1 / self.tracking_rate_hz:.3g} s")
        if self.controller_law not in ("inertia_weighted", "diagonal"):
            raise SettingsError(f"controller law must be inertia_weighted or diagonal, got {self.controller_law!r}")
        if not 0 <= self.torque_headroom < 1:
            raise SettingsError(f"torque headroom must be in [0, 1), got {self.torque_headroom}")
        if self.engine not in ENGINES:
            raise SettingsError(f"engine must be one of {list(ENGINES)}, got {self.engine!r}")
        if self.through_capture and self.engine != "mujoco":
            raise SettingsError(f"through_capture needs engine 'mujoco' (its plant holds the target and the grip), got {self.engine!r}")
        self.capture.checked()
        if self.approach not in APPROACHES:
            raise SettingsError(f"approach must be one of {list(APPROACHES)}, got {self.approach!r}")
        if self.preload_reference not in PRELOAD_REFERENCES:
            raise SettingsError(f"preload_reference must be one of {list(PRELOAD_REFERENCES)}, got {self.preload_reference!r}")
        if not (10 <= self.controller_rate_hz <= 10000):
            raise SettingsError(f"controller rate must be in [10, 10000] Hz, got {self.controller_rate_hz}")
        return self


@dataclass(frozen=True)
class Replan:
    """One plan request of the run."""

    t_request_s: float
    t_join_s: float
    status: str
    wall_s: float
    late: bool
    tf_s: float
    contact_time_s: float
    """Where this plan puts contact (simulation time), s (NaN if not solved)."""
    join_jump_rad: float
    """max |q_new(t_j) - q_executing(t_j)| over the joints, rad (NaN for the first plan)."""
    join_jump_rad_s: float
    used: bool
    diagnosis: tuple[str, ...] = ()
    """Why a plan was not used (the plan's diagnosis)."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Contact:
    time_s: float
    position_error_m: float
    velocity_error_mps: float
    axis_error_deg: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class SimResult:
    scenario: str
    seed: int
    settings: SimSettings
    noise: NoiseModel
    controller: dict[str, Any]
    contact: Contact | None
    replans: list[Replan]
    series: dict[str, list[float]]
    estimates: list[EstimateErrors] = field(default_factory=list)
    failure: str = ""
    """Why there was no contact (the first plan failed), else empty."""
    capture: CaptureOutcome | None = None
    post_capture: PostCapture | None = None
    """Through capture only (``SimSettings.through_capture``; ``post_capture`` if the grip closed)."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "scenario": self.scenario,
            "seed": self.seed,
            "tracking_rate_hz": self.settings.tracking_rate_hz,
            "settings": dataclasses.asdict(self.settings),
            "noise": self.noise.to_dict(),
            "controller": self.controller,
            "contact": None if self.contact is None else self.contact.to_dict(),
            "capture": None if self.capture is None else dataclasses.asdict(self.capture),
            "post_capture": None if self.post_capture is None else dataclasses.asdict(self.post_capture),
            "failure": self.failure,
            "replans": [r.to_dict() for r in self.replans],
            "solve_time_model": "the plant waits while the planner solves; a plan takes effect latency_s after its request (wall times in replans)",
            "series": self.series,
            "estimates": [dataclasses.asdict(e) for e in self.estimates],
        }


def axis_error_deg(R_tool: np.ndarray, axis: np.ndarray) -> float:
    a = axis / np.linalg.norm(axis)
    return math.degrees(math.acos(float(np.clip(R_tool[:, TOOL_AXIS] @ a, -1.0, 1.0))))


def simulate(
    service: PlanningService,
    request: CaptureRequest,
    nominal: Plan,
    noise: NoiseModel,
    settings: SimSettings,
    seed: int,
    *,
    name: str = "sim",
    progress: Callable[[str], None] | None = None,
) -> SimResult:
    """One closed-loop run (the module text).

    Args:
        service: plans for the chaser (the planner's model: the URDF).
        request: the scenario's request (limits, weights, t_f bounds, initial configuration).
        nominal: the scenario planned without errors (gives the true target motion).
        noise: estimate and model errors; seed: the run's random numbers.
    """
    settings = settings.checked()
    say = progress or (lambda _text: None)
    chaser = service.chaser
    truth: TargetMotion = nominal.target
    rng = np.random.default_rng(seed)
    estimator = Estimator(truth, noise, rng, chaser.planar)
    est_period = 1.0 / noise.estimate_rate_hz
    estimates: list[tuple[TargetEstimate, EstimateErrors]] = []

    def latest_estimate(t: float) -> TargetEstimate:
        k = int(math.floor(t / est_period + 1e-9))
        while len(estimates) <= k:
            estimates.append(estimator.estimate(len(estimates) * est_period))
        return estimates[k][0]

    # 2. the pre-load from the first estimate, with the planner's model
    first = latest_estimate(0.0)
    body0 = estimator.body(0.0)
    q0 = np.array(request.q0, dtype=float)
    L_est = momentum_to_balance(chaser, q0, TargetMotion(body0, first.state_at_start(body0)), settings.preload_reference)
    v0 = preload_base_velocity(chaser, q0, L_est)
    if settings.approach == "naive":  # at rest, no pre-load; the torques alone, no Eq. 6
        v0 = np.zeros(chaser.model.nv)
        request = dataclasses.replace(request, kappa=(0.0, 0.0, 1.0), eq6=False, v0=v0)
    if settings.engine == "mujoco":
        plant: Plant | MujocoPlant = MujocoPlant(chaser, noise.base_inertia_error, q0, v0, target=truth if settings.through_capture else None)
    else:
        plant = Plant(chaser, noise.base_inertia_error, q0, v0)
    gains = ControllerGains.critically_damped(chaser, q0, settings.bandwidth_hz, rate_hz=settings.controller_rate_hz, law=settings.controller_law)
    limits = request.limits(chaser)
    controller = JointTrackingController(chaser, gains, limits.tau_limit)
    if settings.torque_headroom > 0:
        request = dataclasses.replace(request, tau_limit=(1.0 - settings.torque_headroom) * limits.tau_limit)
    nb = chaser.nv_base

    tracking = TrackingSettings(settings.tf_band_s, settings.min_horizon_s)

    def plan_from(t_request: float, reference: Executing | None) -> tuple[Plan | None, Replan]:
        t_join = t_request + settings.latency_s
        est = latest_estimate(t_request)
        body = estimator.body(t_request)
        target_state = est.state_at_start(body, t_join - est.stamp_s)
        measured = ChaserState.checked(chaser, t_request, plant.q, plant.v, "plant state")
        base = dataclasses.replace(request, target_body=body)
        t0 = time.perf_counter()
        try:
            if reference is None:
                # the first plan: the arm held at rest until it starts
                held = ChaserState(t_request, measured.q, np.concatenate([measured.v[:nb], np.zeros(chaser.n_arm)]))
                start = propagate(chaser, held, t_join - t_request)
                req, warm_start = dataclasses.replace(base, target_state=target_state, state_at_tf=False, q0=start.q, v0=start.v), None
            else:
                join = join_request(chaser, base, reference, measured, t_join, target_state, tracking)
                req, warm_start = join.request, join.warm_start
            plan = service.plan(req, name=f"{name} t={t_request:.2f}", warm_start=warm_start)
            status = str(plan.status)
        except FFPlannerError as exc:
            plan, status = None, f"refused: {exc}"
        wall = time.perf_counter() - t0
        ok = plan is not None and plan.solved
        jump_q = jump_v = math.nan
        if ok and reference is not None:
            assert plan is not None
            jump_q, jump_v = join_jump(plan, reference, t_join)
        record = Replan(
            t_request_s=t_request,
            t_join_s=t_join,
            status=status,
            wall_s=wall,
            late=wall > settings.latency_s,
            tf_s=plan.tf if ok and plan is not None else math.nan,
            contact_time_s=t_join + plan.tf if ok and plan is not None else math.nan,
            join_jump_rad=jump_q,
            join_jump_rad_s=jump_v,
            used=ok,
            diagnosis=() if ok or plan is None else tuple(plan.diagnosis[:3]),
        )
        say(
            f"  plan requested at t = {t_request:.2f} s: {status}, {wall:.2f} s wall"
            + (f", contact at {record.contact_time_s:.3f} s" if ok else f" ({'; '.join(record.diagnosis)})")
        )
        return (plan if ok else None), record

    # 3. the first plan
    plan, record = plan_from(0.0, None)
    replans = [record]
    series: dict[str, list[float]] = {k: [] for k in ("t", "predicted_miss_m", "tracking_error_rad", "tool_to_grasp_m")}
    # through capture: the momenta of base, arm and target along the target's axis, as MuJoCo has them
    momenta = settings.through_capture and isinstance(plant, MujocoPlant)
    if momenta:
        series.update({"L_base_nms": [], "L_arm_nms": [], "L_target_nms": []})
    if plan is None:
        return SimResult(name, seed, settings, noise, gains.to_dict(), None, replans, series, [e for _, e in estimates], failure=record.status)
    reference = Executing(plan, record.t_join_s)
    pending: tuple[Plan, float] | None = None
    dt = 1.0 / settings.controller_rate_hz
    next_replan = 1.0 / settings.tracking_rate_hz if settings.tracking_rate_hz > 0 else math.inf
    record_every = max(1, round(settings.controller_rate_hz / settings.record_rate_hz))
    step = 0
    while plant.t < reference.end_s - 1e-12:
        t = plant.t
        if pending is not None and t >= pending[1] - JOIN_TOLERANCE_S:
            reference = Executing(pending[0], pending[1])
            pending = None
        if t >= next_replan - 1e-12:
            if reference.end_s - (t + settings.latency_s) >= settings.min_horizon_s and pending is None:
                new, rec = plan_from(t, reference)
                replans.append(rec)
                if new is not None:
                    pending = (new, rec.t_join_s)
            next_replan += 1.0 / settings.tracking_rate_hz
        ref = reference.at(t)
        if step % record_every == 0:
            tool, _ = plant.tool()
            g_tc = truth.grasp(reference.end_s)[0]
            series["t"].append(t)
            series["predicted_miss_m"].append(float(np.linalg.norm(reference.plan.grasp_position[-1] - g_tc)))
            series["tracking_error_rad"].append(float(np.max(np.abs(ref[0] - plant.q[chaser.nq_base :]))))
            series["tool_to_grasp_m"].append(float(np.linalg.norm(tool.translation - truth.grasp(t)[0])))
            if momenta:
                assert isinstance(plant, MujocoPlant)
                axis, parts = plant.momentum_axis(), plant.body_momenta()
                for part in ("base", "arm", "target"):
                    series[f"L_{part}_nms"].append(float(axis @ parts[part]))
        tau = controller.torque(plant.q, plant.v, ref)
        plant.step(tau, min(dt, reference.end_s - t))
        step += 1

    # 5. contact
    tool, twist = plant.tool()
    g_pos, g_vel, g_axis = truth.grasp(plant.t)
    contact = Contact(
        time_s=plant.t,
        position_error_m=float(np.linalg.norm(tool.translation - g_pos)),
        velocity_error_mps=float(np.linalg.norm(twist.linear - g_vel)),
        axis_error_deg=axis_error_deg(tool.rotation, g_axis),
    )
    say(
        f"  contact at t = {contact.time_s:.3f} s: {1000 * contact.position_error_m:.1f} mm, "
        f"{1000 * contact.velocity_error_mps:.1f} mm/s, {contact.axis_error_deg:.2f} deg"
    )
    result = SimResult(name, seed, settings, noise, gains.to_dict(), contact, replans, series, [e for _, e in estimates])
    if settings.through_capture and isinstance(plant, MujocoPlant):
        result.capture, result.post_capture = through_capture(plant, controller.tau_limit, settings.capture, dt)
        say(f"  capture: {'closed' if result.capture.success else 'failed: ' + result.capture.reason}")
    return result

