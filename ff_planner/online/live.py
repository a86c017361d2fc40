"""One live plan: which start, which request, which warm start, and what the clock makes of
the outcome.

``LivePlanner`` owns what persists between the plans of a running service: the core's
``PlanningService`` (its NLPs), the learnt latency allowance (``ff_planner.latency``), the
last solved plan (a warm start) and the schedule of published trajectories (what a tracking
re-plan joins). For each job it picks one of four modes, on the node's clock (s):

- **tracking**: a published trajectory executes and ``tracking_rate_hz`` > 0: the re-plan
  starts at max(now + allowance, the latest start) from the executing trajectory's state
  there (``ff_planner.tracking.join_request``); it is refused if its first point jumps from
  the executing one (more than ``JOIN_JUMP_RAD`` / ``JOIN_JUMP_RAD_S``);
- **same window**: a published window's plan starts later than now + allowance + the finish
  margin: a newer estimate plans that start again, warm from it;
- **window**: ``capture_window_s`` > 0: the earliest start in reach within the horizon
  (``PlanningService.plan_window``), from the measured chaser propagated to each start;
- **fixed start**: the estimate's stamp + ``start_delay_s``, no earlier than now + allowance.

A plan solved after its start is ``LATE``, one whose goal was cancelled or superseded is
``CANCELLED`` / ``SUPERSEDED``, one solved after the node stopped serving is ``CANCELLED``:
none of those is published. Only solved plans teach the allowance, and not a stretched
approach's (planned far ahead of its start).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ff_planner.chaser_state import ChaserState
from ff_planner.errors import RefusedInput, ServiceClosed
from ff_planner.latency import LatencyAllowance
from ff_planner.model import Chaser
from ff_planner.online import requests
from ff_planner.online.jobs import Job
from ff_planner.online.params import NodeConfig
from ff_planner.plan import Plan
from ff_planner.progress import Progress
from ff_planner.service import FINISH_MARGIN_S, WINDOW_STEP1_STARTS, PlannerSettings, PlanningService
from ff_planner.status import PlanStatus
from ff_planner.tracking import Executing, Schedule, join_jump, join_request
from ff_planner.window import live_horizon_s, stretch_bound
from ff_planner.window_search import attempt_options

__all__ = ["LivePlanner", "Outcome", "finish_margin", "JOIN_JUMP_RAD", "JOIN_JUMP_RAD_S"]

JOIN_JUMP_RAD = 1e-6
JOIN_JUMP_RAD_S = 1e-4
"""A tracking re-plan whose first point is further than this from the executing trajectory at
the join is not published (issue #10: continuous joins)."""


def finish_margin(allowance_s: float) -> float:
    """How long before its start a plan's solve is stopped (it could no longer be sampled,
    verified and sent in time), on the node's clock: ``FINISH_MARGIN_S``, and at most half the
    latency allowance (a simulator's clock running at a tenth of the wall clock, with a 0.3 s
    allowance, would otherwise stop every tracking re-plan at once), s."""
    return min(FINISH_MARGIN_S, 0.5 * allowance_s)


@dataclass(frozen=True)
class Outcome:
    """A job's plan and what was decided about it.

    ``plan.status`` is final (late, superseded, a jump at the join already applied);
    ``publish`` is True for a solved plan to send (the schedule already holds it);
    ``start_s`` is the plan's start on the node's clock; ``values`` are diagnostic key/values."""

    plan: Plan
    start_s: float
    mode: str
    publish: bool
    values: dict[str, str]


def _with(plan: Plan, status: PlanStatus, text: str) -> Plan:
    return dataclasses.replace(plan, status=status, status_text=text)


class LivePlanner:
    """The live planning policy (module text). Not thread-safe: the worker owns it.

    Args:
        chaser: the loaded chaser model.
        clock: the node's clock, s (sim time when replaying a bag).
        log: one line of text per plan begun (INFO).
        progress: the service's build and solver lines.
        latency: the allowance to learn in (kept by the caller across configure / cleanup).
        make_service: ``PlanningService``'s constructor (a stand-in in tests).
    """

    def __init__(
        self,
        chaser: Chaser,
        clock: Callable[[], float],
        *,
        log: Callable[[str], None] = lambda _text: None,
        progress: Callable[[str], None] | None = None,
        latency: LatencyAllowance | None = None,
        make_service: Callable[..., PlanningService] = PlanningService,
    ) -> None:
        self.chaser = chaser
        self._clock = clock
        self._log = log
        self._progress = progress
        self.latency = latency or LatencyAllowance(0.0)
        self._make_service = make_service
        self.service: PlanningService | None = None
        self._structure: tuple[Any, ...] | None = None
        self.rebuild_failed: tuple[Any, ...] | None = None
        """The structure an eager rebuild failed for: not tried again (a plan still tries)."""
        self.warm_plan: Plan | None = None
        """The last solved plan of the current structure: an estimate's warm start."""
        self.executing: Schedule | None = None
        """The trajectories published for the approach under way: what a tracking re-plan joins."""

    # -- the NLPs -----------------------------------------------------------------------------
    def structure_stale(self, cfg: NodeConfig) -> bool:
        """A structural parameter changed since the service was built (and no rebuild for it
        failed)."""
        return self.service is not None and cfg.structure() not in (self._structure, self.rebuild_failed)

    def ensure_service(self, cfg: NodeConfig, *, building: Callable[[], None] = lambda: None) -> PlanningService:
        """The planning service for ``cfg``: built once (NLPs included), reconfigured when a
        structural parameter changed (only what changed is rebuilt; the warm plan and the
        schedule are dropped). ``building`` is called before a build begins."""
        settings = PlannerSettings(method=cfg["collocation_method"], nodes=cfg["nodes"], step1_nodes=cfg["step1_nodes"])
        if self.service is None:
            building()
            service = self._make_service(self.chaser, settings, progress=self._progress)
            self.service = service
            # a window search's stretched approaches have their own step 2 (load it now, not
            # during the first of them: 2.3 s from the cache)
            service.warm_up(stretch=float(cfg["capture_window_s"]) > 0)
        elif self._structure != cfg.structure():
            building()
            self.warm_plan, self.executing = None, None
            self.service.reconfigure(settings, grasp_frame=cfg["grasp_frame"])
        if self.service is None:
            raise ServiceClosed("the planner was closed while it was built (the node was cleaned up)")
        self._structure = cfg.structure()
        self.rebuild_failed = None
        return self.service

    def rebuild(self, cfg: NodeConfig, *, building: Callable[[], None] = lambda: None) -> str | None:
        """Rebuild for ``cfg`` now (a structural change, while no plan waits); the failure's
        text, or None. A failed structure is not tried again by ``structure_stale``."""
        try:
            self.ensure_service(cfg, building=building)
        except Exception as exc:  # noqa: BLE001 - any failure: not again for this structure, no busy loop
            self.rebuild_failed = cfg.structure()
            return repr(exc)
        return None

    def close(self) -> None:
        if self.service is not None:
            self.service.close()
        self.service, self._structure, self.rebuild_failed = None, None, None
        self.warm_plan, self.executing = None, None

    def cancel(self) -> None:
        """Stop a running solve at its next iteration."""
        if self.service is not None:
            self.service.cancel()

    # -- the schedule -------------------------------------------------------------------------
    def tracking(self, cfg: NodeConfig, now_s: float) -> bool:
        """A published trajectory is executing (or about to) and tracking is on."""
        return cfg["tracking_rate_hz"] > 0 and self.executing is not None and now_s < self.executing.end_s

    def replan_period_s(self, cfg: NodeConfig, now_s: float) -> float:
        """How often an estimate is planned: ``1 / tracking_rate_hz`` while tracking, else
        ``min_replan_period_s``, s."""
        return 1.0 / cfg["tracking_rate_hz"] if self.tracking(cfg, now_s) else float(cfg["min_replan_period_s"])

    def pending(self, cfg: NodeConfig, now_s: float, allowance_s: float) -> Executing | None:
        """The published plan whose start is still far enough ahead to plan it again from a
        newer estimate (at least the latency allowance), when capture windows are on."""
        if cfg["capture_window_s"] <= 0 or self.executing is None:
            return None
        latest = self.executing.latest
        return latest if latest.start_s >= now_s + allowance_s + finish_margin(allowance_s) else None

    def holding(self, cfg: NodeConfig, now_s: float) -> bool:
        """No estimate is planned now: tracking, but too near contact for another re-plan
        (``tracking.min_horizon_s``); or, not tracking, a published window's plan starts
        within the latency allowance or is executing (it is not replaced: a new window is
        searched after its contact)."""
        schedule = self.executing
        if schedule is None or now_s >= schedule.end_s:
            return False
        allowance = self.latency.allowance_s()
        if self.tracking(cfg, now_s):
            join = max(now_s + allowance, schedule.latest.start_s)
            return schedule.end_s - join < cfg["tracking.min_horizon_s"]
        return cfg["capture_window_s"] > 0 and schedule.latest.start_s < now_s + allowance + finish_margin(allowance)

    # -- one plan -----------------------------------------------------------------------------
    def plan(
        self,
        job: Job,
        cfg: NodeConfig,
        measured: ChaserState | None,
        *,
        serving: Callable[[], bool] = lambda: True,
        feedback: Callable[[Progress], None] | None = None,
    ) -> Outcome:
        """Plan ``job`` (its estimate checked, ``measured`` the chaser's start or None for the
        assumed one) and decide what its outcome is (module text). ``serving`` says whether
        the node still publishes when the plan is ready. Raises ``FFPlannerError`` for a
        request the core refuses."""
        service = self.ensure_service(cfg)
        estimate = job.estimate
        if estimate is None:
            raise RefusedInput("no estimate")
        begun = self._clock()
        self.latency.configure(cfg["latency_allowance_s"], cfg["learn_latency_allowance"], cfg["max_latency_allowance_s"])
        allowance = self.latency.allowance_s()
        executing = self.executing if job.kind == "estimate" and self.tracking(cfg, begun) else None
        pending = self.pending(cfg, begun, allowance) if job.kind == "estimate" and executing is None else None
        late = False

        def stop_at(start: float) -> Callable[[], bool]:
            """The solve's stop: a goal's cancel, or the plan can no longer be ready before
            ``start`` (then answered LATE)."""

            def stop() -> bool:
                nonlocal late
                if job.kind == "goal" and job.stop.is_set():
                    return True
                if self._clock() > start - finish_margin(allowance):
                    late = True
                    return True
                return False

            return stop

        body = requests.target_body(cfg, job.request)
        common: dict[str, Any] = dict(
            name=job.request_id or ("tracking" if executing is not None else "estimate"),
            time_limit_s=cfg["solver_time_limit_s"],
            max_refined_nodes=cfg["max_refined_nodes"],
            tolerances=requests.verify_tolerances(cfg),
            progress=feedback,
        )
        warm_ok = cfg["warm_start"] and job.kind == "estimate"
        t_ref = begun  # the window search's time base (its own below)
        if executing is not None:
            mode = "tracking"
            if measured is None:
                raise RefusedInput("tracking re-plans need chaser_state_source: measured (the base is not known otherwise)")
            start_s = max(begun + allowance, executing.latest.start_s)
            base = requests.capture_request(cfg, service.chaser, body, estimate, start_s)
            join = join_request(service.chaser, base, executing, measured, start_s, base.target_state, requests.tracking_settings(cfg))
            self._say_planning(job, start_s, begun, f", joining the trajectory ending at {executing.end_s:.3f} s")
            plan = service.plan(join.request, warm_start=join.warm_start, should_stop=stop_at(start_s), max_starts=WINDOW_STEP1_STARTS, **common)
        elif pending is not None:
            # a newer estimate of the window already published: the same start, warm from its plan
            mode = "same window"
            start_s = pending.start_s
            request = requests.capture_request(cfg, service.chaser, body, estimate, start_s, measured)
            if pending.plan.stretched:  # its own t_f bound (plan_window's stretch_tf_max_s)
                request = dataclasses.replace(request, tf_max_s=stretch_bound(request.tf_max_s, cfg["stretch_tf_max_s"]))
            if measured is None and pending.plan.chaser_start is not None:
                # the assumed chaser coasted to this start in the window's plan: the same here
                request = dataclasses.replace(request, q0=np.asarray(pending.plan.chaser_start.q0, dtype=float))
            self._say_planning(job, start_s, begun, ", the published window again")
            warm = pending.plan if cfg["warm_start"] else None
            # the window search's solver settings for its start (when the warm start fails, the
            # cold pipeline ran up to 692 step-1 iterations from the coasting guess, 5.5 s); the
            # same start, so step 2 starts IPOPT's barrier low (Trajectory.same_start)
            plan = service.plan(
                request, warm_start=warm, warm_same_start=True, should_stop=stop_at(start_s), **attempt_options(pending.plan.stretched), **common
            )
            if pending.plan.stretched and plan.window is None:  # still a stretched approach (its bound, no allowance learnt)
                plan = dataclasses.replace(plan, window={"stretched": True, "same_window": True})
        elif cfg["capture_window_s"] > 0:
            mode = "window"
            # the search's time base: now for the measured chaser (propagated from its stamp);
            # for the assumed one, the earliest start, where it is as the parameters assume
            # (pre-loaded, arm at rest) and from where it coasts
            t_ref = max(begun, estimate.stamp_s, measured.stamp_s if measured is not None else -math.inf)
            if measured is None:
                t_ref = max(t_ref, estimate.stamp_s + float(cfg["start_delay_s"]))
            request = requests.capture_request(cfg, service.chaser, body, estimate, t_ref, measured)
            earliest = max(0.0, estimate.stamp_s + float(cfg["start_delay_s"]) - t_ref)
            horizon = live_horizon_s(request, cfg["capture_window_s"])
            self._say_planning(job, t_ref + earliest, begun, f", searching the capture window up to {horizon:.1f} s later")
            base_s = t_ref
            plan = service.plan_window(
                request,
                earliest_start_s=earliest,
                horizon_s=horizon,
                clock=lambda: self._clock() - base_s,
                lead_s=allowance,
                finish_s=finish_margin(allowance),
                warm_start=self.warm_plan if warm_ok else None,
                should_stop=job.stop.is_set if job.kind == "goal" else None,
                stretch_tf_max_s=float(cfg["stretch_tf_max_s"]),
                **common,
            )
            start_s = t_ref + plan.start_offset_s
        else:
            mode = "fixed start"
            start_s = requests.start_time_s(estimate, cfg, begun + allowance, measured)
            request = requests.capture_request(cfg, service.chaser, body, estimate, start_s, measured)
            self._say_planning(job, start_s, begun, "")
            warm = self.warm_plan if warm_ok else None
            plan = service.plan(request, warm_start=warm, should_stop=stop_at(start_s), max_starts=WINDOW_STEP1_STARTS, **common)
        ready = self._clock()
        if late and not plan.solved:
            plan = _with(
                plan,
                PlanStatus.LATE,
                f"stopped {ready - begun:.2f} s after it was begun: it could no longer be ready before its start "
                f"at {start_s:.3f} s (latency allowance {allowance:.2f} s)",
            )
        if plan.solved and not plan.stretched:
            attempts = (plan.window or {}).get("attempts") or []
            attempt_begun = attempts[-1].get("clock_begun_s") if attempts else None
            self.latency.record(ready - (t_ref + float(attempt_begun)) if attempt_begun is not None else ready - begun)
        values = {
            "start_in_s": f"{start_s - ready:.3f}",
            "latency_allowance_s": f"{allowance:.3f}",
            "tracking": str(executing is not None),
            "mode": mode,
            "start_offset_s": f"{plan.start_offset_s:.3f}",
        }
        plan = self._judged(plan, job, executing, start_s, begun, ready, allowance, values, serving)
        if plan.solved:
            self.warm_plan = plan
            sent = Executing(plan, start_s)
            # a tracking re-plan joins the schedule; a window's (re-)plan replaces what waits
            self.executing = executing.then(sent, ready) if executing is not None else Schedule((sent,))
        return Outcome(plan, start_s, mode, plan.solved, values)

    def _judged(
        self,
        plan: Plan,
        job: Job,
        executing: Schedule | None,
        start_s: float,
        begun: float,
        ready: float,
        allowance: float,
        values: dict[str, str],
        serving: Callable[[], bool],
    ) -> Plan:
        """The plan's final status: a jump at the join, ready after its start, its goal
        cancelled or superseded, or the node no longer serving turn a solved plan into one
        that is not published (``values`` gets the join's jump)."""
        if plan.solved and executing is not None:
            jump_q, jump_v = join_jump(plan, executing, start_s)
            values.update(join_jump_rad=f"{jump_q:.2e}", join_jump_rad_s=f"{jump_v:.2e}")
            if jump_q > JOIN_JUMP_RAD or jump_v > JOIN_JUMP_RAD_S:
                plan = _with(
                    plan,
                    PlanStatus.VERIFICATION_FAILED,
                    f"the re-plan jumps at the join: {jump_q:.2e} rad, {jump_v:.2e} rad/s (at most {JOIN_JUMP_RAD} rad, {JOIN_JUMP_RAD_S} rad/s)",
                )
        if plan.solved and ready > start_s:
            plan = _with(
                plan,
                PlanStatus.LATE,
                f"solved and verified {ready - begun:.2f} s after it was begun, {ready - start_s:.2f} s after its "
                f"start: not published (latency allowance {allowance:.2f} s, now {self.latency.allowance_s():.2f} s)",
            )
        if job.stop.is_set() and (plan.status is PlanStatus.CANCELLED or plan.solved):
            why = "replaced by a newer goal" if job.superseded else "cancelled"
            when = "after it was solved: not published" if plan.solved else f"while it was planned ({plan.status_text})"
            plan = _with(plan, PlanStatus.SUPERSEDED if job.superseded else PlanStatus.CANCELLED, f"{why} {when}")
        if plan.solved and not serving():
            plan = _with(plan, PlanStatus.CANCELLED, "solved after the node was deactivated: not published")
        return plan

    def _say_planning(self, job: Job, start_s: float, begun: float, how: str) -> None:
        estimate = job.estimate
        assert estimate is not None
        self._log(
            f"planning {job.request_id or 'an estimate'} stamped {estimate.stamp_s:.3f} s "
            f"(spin {np.degrees(np.linalg.norm(estimate.angular_velocity)):.3f} deg/s): start at {start_s:.3f} s, "
            f"{start_s - begun:.2f} s ahead{how}"
        )
