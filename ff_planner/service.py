"""The planning service: the one door into the core for the CLI, the ROS node and the tools.

    service = PlanningService(load_chaser(urdf, "planar", "grasp_tool"), PlannerSettings())
    service.warm_up()                       # builds the NLPs once, returns the seconds spent
    plan = service.plan(request)            # solve -> sample -> verify -> assemble: a Plan
    plan.save("plan.json")

A plan runs the two solver steps (``ff_planner.planner``), samples the solution
(``ff_planner.sampling``), verifies it against numeric Pinocchio and coal
(``ff_planner.verify``) and assembles the typed ``Plan`` (``ff_planner.assemble``). Nothing
symbolic is built per request: the NLPs are built once per structure and reused; only
``reconfigure`` with a structural change builds new ones. One plan runs at a time (a second
caller waits); ``cancel`` stops the running plan at its next solver iteration.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ff_planner.assemble import assemble_plan, unconverged_plan, unsolved_plan
from ff_planner.errors import RequestError, ServiceClosed
from ff_planner.model.robot import Chaser, RootJoint, load_chaser
from ff_planner.ocp.nlp_cache import NLPCache
from ff_planner.plan import Plan
from ff_planner.planner import Planner, SolveOutcome, StateGuessKind, Trajectory
from ff_planner.prechecks import check_plane, infeasibility, plane_projection
from ff_planner.progress import ProgressClock, ProgressSink
from ff_planner.refinement import (
    MAX_REFINED_NODES,
    MIN_SAMPLE_PERIOD_S,
    REFINE_FACTOR,
    StopToken,
    failed_checks,
    sample_and_verify,
    with_earlier_rounds,
)
from ff_planner.request import CaptureRequest
from ff_planner.settings import METHODS, NLPKey, PlannerSettings
from ff_planner.solver_memory import tune_malloc
from ff_planner.status import PlanStatus
from ff_planner.verify import Remedy, VerifyTolerances
from ff_planner.window import MAX_WINDOW_S, VERDICT_ITERATIONS
from ff_planner.window_search import FINISH_MARGIN_S, MAX_WINDOW_ATTEMPTS, WINDOW_STEP1_STARTS, search_window

__all__ = [
    "PlanningService",
    "Reconfiguration",
    "PlannerSettings",
    "METHODS",
    "MIN_SAMPLE_PERIOD_S",
    "FINISH_MARGIN_S",
    "MAX_WINDOW_ATTEMPTS",
    "WINDOW_STEP1_STARTS",
]


@dataclass(frozen=True)
class Reconfiguration:
    """What ``PlanningService.reconfigure`` changed.

    Attributes:
        changed: names of the settings that changed (``grasp_frame`` included).
        rebuilt: the NLPs built for it (empty if nothing structural changed).
        build_s: seconds spent building them.
    """

    changed: tuple[str, ...]
    rebuilt: tuple[NLPKey, ...]
    build_s: float

    @property
    def structural(self) -> bool:
        return bool(self.rebuilt)

    def __str__(self) -> str:
        if not self.changed:
            return "nothing changed"
        built = ", ".join(f"{k.method}/{k.nodes}/{k.objective}" for k in self.rebuilt) or "none"
        return f"changed {', '.join(self.changed)}; NLPs built: {built} ({self.build_s:.1f} s)"


class PlanningService:
    """Plans verified capture approaches for one chaser.

    Args:
        chaser: the chaser model (``ff_planner.model.load_chaser``).
        settings: the planner's transcription and solver settings.
        tolerances: what verification allows.
        progress: called with one line of text per stage (NLP builds, solver steps).
        nlp_cache: where built NLPs are kept on disk (``ff_planner.planner.Planner``): True
            for the default folder, False for none, or an ``NLPCache``.
    """

    def __init__(
        self,
        chaser: Chaser,
        settings: PlannerSettings | None = None,
        *,
        tolerances: VerifyTolerances | None = None,
        progress: Callable[[str], None] | None = None,
        nlp_cache: NLPCache | bool = True,
    ) -> None:
        self._progress = progress
        self._say(f"solver memory: {tune_malloc()}")
        self._planner = Planner(chaser, settings or PlannerSettings(), progress=progress, nlp_cache=nlp_cache)
        self.tolerances = tolerances or VerifyTolerances()
        self._warm_stretch = False
        """``warm_up(stretch=True)`` was asked: the stretched step 2 is built with the others."""
        self._lock = threading.Lock()
        """Held while planning or reconfiguring: one at a time."""
        self._run_lock = threading.Lock()
        self._running: StopToken | None = None
        self._closed = False
        self._halvings: dict[tuple[str, int, float], int] = {}
        """(method, nodes, requested sample period) -> how many halvings of that period the
        last verified plan's file needed (``_sample_and_verify`` starts there)."""

    @classmethod
    def from_urdf(
        cls, urdf: str, root_joint: RootJoint, grasp_frame: str, settings: PlannerSettings | None = None, **kwargs: object
    ) -> PlanningService:
        """A service for the chaser in ``urdf`` (a path or the URDF text)."""
        return cls(load_chaser(urdf, root_joint, grasp_frame), settings, **kwargs)  # type: ignore[arg-type]

    # -- what it is ---------------------------------------------------------------------------
    @property
    def chaser(self) -> Chaser:
        return self._planner.chaser

    @property
    def settings(self) -> PlannerSettings:
        return self._planner.settings

    @property
    def planner(self) -> Planner:
        """The solver pipeline behind the service (for tests and studies of the NLPs)."""
        return self._planner

    @property
    def ready(self) -> bool:
        """True when the NLPs of the current settings (``PlannerSettings.keys``) are built."""
        built = set(self._planner.built)
        return set(self.settings.keys) <= built

    def _say(self, text: str) -> None:
        if self._progress is not None:
            self._progress(text)

    # -- building -----------------------------------------------------------------------------
    def warm_up(self, stretch: bool = False) -> float:
        """Build the NLPs of the current settings, step 2's fallback included (a no-op once
        built); returns the seconds spent building. ``stretch``: also the step 2 of stretched
        approaches (``PlannerSettings.stretch_key``: ``plan_window`` plans them with it), then
        and after every ``reconfigure``."""
        with self._lock:
            self._warm_stretch = self._warm_stretch or stretch
            return self._build()[1]

    def _stretch_keys(self, settings: PlannerSettings) -> tuple[NLPKey, ...]:
        """The stretched step 2's key when ``warm_up(stretch=True)`` asked for it (and it is not
        the settings' own step 2), else none."""
        wanted = self._warm_stretch and settings.stretch_key not in settings.keys
        return (settings.stretch_key,) if wanted else ()

    def _build(self, fallback: bool = True) -> tuple[tuple[NLPKey, ...], float]:
        """Build what ``warm_up`` does; without ``fallback``, only the two steps (a plan with
        no warm-up loads step 2's fallback only if it needs it: 2.8 s that one CLI plan of a
        converging shooting step 2 does not spend)."""
        planner = self._planner
        if fallback:
            keys = self.settings.keys + self._stretch_keys(self.settings)
        else:
            keys = (self.settings.step1_key, self.settings.step2_key)
        todo = [k for k in keys if k not in planner.built]
        start = time.perf_counter()
        for key in todo:
            if self._closed:
                raise ServiceClosed("the planning service is closed: no NLP is built")
            planner.nlp(key)
        build_s = time.perf_counter() - start
        if todo:
            self._say(f"NLPs ready in {build_s:.1f} s")
        return tuple(todo), build_s

    def reconfigure(self, settings: PlannerSettings | None = None, *, grasp_frame: str | None = None) -> Reconfiguration:
        """Change the settings and/or the grasp frame between plans (waits for a running one).

        Only what is structural is rebuilt: a new grasp frame rebuilds the symbolic problem
        and both NLPs; new settings build the NLPs whose keys changed and drop unused ones.
        Returns what changed and what was built.
        """
        with self._lock:
            new = settings or self.settings
            changed = self.settings.changed_fields(new)
            if grasp_frame is not None and grasp_frame != self.chaser.grasp_frame:
                chaser = dataclasses.replace(self.chaser, grasp_frame=grasp_frame)
                self._planner = Planner(chaser, new, progress=self._progress, nlp_cache=self._planner.nlp_cache or False)
                changed.append("grasp_frame")
            else:
                self._planner.settings = new
                self._planner.drop_unused(also=self._stretch_keys(new))
            rebuilt, build_s = self._build()
            result = Reconfiguration(tuple(changed), rebuilt, build_s)
            self._say(f"reconfigured: {result}")
            return result

    # -- planning -----------------------------------------------------------------------------
    def plan(
        self,
        request: CaptureRequest,
        *,
        name: str = "request",
        time_limit_s: float | None = None,
        warm_start: Plan | Trajectory | None = None,
        warm_same_start: bool = False,
        tolerances: VerifyTolerances | None = None,
        should_stop: Callable[[], bool] | None = None,
        progress: ProgressSink | None = None,
        max_refined_nodes: int = MAX_REFINED_NODES,
        max_starts: int | None = None,
        step1_max_iter: int | None = None,
        step1_first_guess: StateGuessKind | None = None,
        verify_unsolved: bool = True,
        stretched: bool = False,
    ) -> Plan:
        """Solve, sample, verify and assemble one request.

        Args:
            request: what to plan for.
            name: written into the plan as ``scenario``.
            time_limit_s: wall-time limit of the solver steps (then status ``timeout``).
            warm_start: a previous plan of this chaser to start step 2 from (step 1 is
                skipped; if step 2 fails from it, the cold pipeline runs), or a solver
                iterate (``Trajectory``: times from 0, this service's OCP states and torques,
                e.g. a stopped plan's ``Plan.solver_iterate``).
            warm_same_start: the ``warm_start`` plan is for this request's start (a newer
                estimate of the window it was published for): step 2 starts IPOPT's barrier low
                from its solution whatever the settings' barrier (``Trajectory.same_start``).
            tolerances: verify with these instead of the service's.
            should_stop: asked at every solver iteration and between the stages; once true,
                the plan stops there (as ``cancel`` does): status ``cancelled``, the stopped
                solve is neither sampled nor verified.
            progress: told each stage and each solver iteration (``ff_planner.progress``).
            max_refined_nodes: the refinement below goes up to this many nodes (at most the
                settings' nodes: a solution that does not verify is answered as it is).
            max_starts: bounds step 1's multi-start (``Planner.solve``).
            step1_max_iter: IPOPT iterations of each step-1 start (``Planner.solve``).
            step1_first_guess: step 1's first state guess (``Planner.solve``).
            verify_unsolved: sample and verify a solve that did not converge (where it stopped);
                False: ``assemble.unconverged_plan`` at once (``plan_window``'s attempts: 0.2 s each).
            stretched: a stretched approach (``plan_window``): step 2 as ``PlannerSettings.stretch_key``
                (its nodes, clearance rows and deferred between-node bounds).

        The samples are at most ``request.sample_period_s`` apart; where the file would not
        replay under linear torque interpolation at that spacing (a check of
        ``Remedy.SAMPLES`` check fails), the spacing is halved and the plan verified again, no
        finer than ``MIN_SAMPLE_PERIOD_S`` (the re-simulations step with the samples, so the
        solution's own checks are re-run more finely too); the plan says the
        spacing it has (``Plan.sample_period_s``) next to the request's
        (``Plan.requested_sample_period_s``).

        Where the solution itself fails verification (it does not re-simulate within the
        tolerances, or its polynomial overshoots a limit between nodes: ``Remedy.NODES``),
        step 2 is solved again from it on ``REFINE_FACTOR`` times the nodes, up to
        ``max_refined_nodes`` (each refined NLP is built once, then kept), within the same
        time limit; the plan says how many nodes it took (``solve.nodes``).

        Before solving, ``ff_planner.prechecks`` refuses an ill-posed request (raises) and
        answers a surely infeasible one at once (status ``infeasible``, ``diagnosis`` naming
        the check: reach, the volume the target sweeps).

        Raises:
            RequestError: the request cannot be posed (a number out of the bounds of
                ``ff_planner.request_schema``, ``CaptureRequest.checked``; a target the OCP
                cannot model, a target out of a planar chaser's plane, a warm start of another
                chaser).
            ServiceClosed: after ``close``.
        """
        clock = ProgressClock(progress)
        request = request.checked()
        with self._lock:
            if self._closed:
                raise ServiceClosed("the planning service is closed")
            clock.stage("prechecks")
            guess = self._trajectory_of(warm_start, request) if isinstance(warm_start, Plan) else warm_start
            if guess is not None and warm_same_start:
                guess = dataclasses.replace(guess, same_start=True)
            check_plane(self.chaser, request)
            for note in plane_projection(self.chaser, request):
                self._say(note)
            findings = infeasibility(self.chaser, request)
            if findings:
                text = "; ".join(str(f) for f in findings)
                self._say(f"not solved: {text}")
                return unsolved_plan(self.chaser, request, PlanStatus.INFEASIBLE, text, [str(f) for f in findings], name)
            self._build(fallback=False)
            token = StopToken(should_stop)
            with self._run_lock:
                self._running = token
                if self._closed:  # closed while the NLPs were built
                    token.set()
            try:
                return self._solve_and_verify(
                    request, name, time_limit_s, guess, tolerances or self.tolerances, token, clock, max_refined_nodes,
                    max_starts, step1_max_iter, step1_first_guess, verify_unsolved, stretched,
                )  # fmt: skip
            finally:
                with self._run_lock:
                    self._running = None

    def plan_window(
        self,
        request: CaptureRequest,
        *,
        earliest_start_s: float = 0.0,
        horizon_s: float = MAX_WINDOW_S,
        name: str = "request",
        clock: Callable[[], float] | None = None,
        lead_s: float = 0.0,
        finish_s: float = FINISH_MARGIN_S,
        time_limit_s: float | None = None,
        max_attempts: int = MAX_WINDOW_ATTEMPTS,
        warm_start: Plan | None = None,
        tolerances: VerifyTolerances | None = None,
        should_stop: Callable[[], bool] | None = None,
        progress: ProgressSink | None = None,
        max_refined_nodes: int = MAX_REFINED_NODES,
        stretch: bool = True,
        stretch_tf_max_s: float | None = None,
        verdict_iterations: int | None = VERDICT_ITERATIONS,
    ) -> Plan:
        """Plan the capture with the earliest start in a window (``ff_planner.window``).

        Starts s in [max(earliest_start_s, clock() + lead_s), that + horizon_s] (s after the
        request's state time; the request's target state must be at t_0) are screened, then
        the promising ones are solved in start order until one verifies. The plan's
        ``start_offset_s`` says where its start fell; its target and chaser states are at
        that start (``Plan.window`` records the search).

        Args:
            clock: the current time on the request's time base (s after its state time), for
                a live request; None: offline, every start is admissible. With a clock, an
                attempt at s is begun only if clock() + lead_s <= s, and stopped as soon as
                clock() > s - finish_s (it could no longer be sampled, verified and sent
                before its start): the search then goes on with a later start.
            lead_s: how long a plan is expected to take (the node's latency allowance), s. An
                attempt stopped late had d s and needed more: the search then expects at least
                ``LATE_LEAD_GROWTH`` x d + finish_s for the next one (``window["lead_s"]``: the
                lead at the end), so that it does not repeat the same late attempt further on.
            finish_s: time kept for sampling, verification and sending after the solve, s.
            time_limit_s: wall-time limit of the whole search's solves (then ``timeout``).
            max_attempts: at most this many starts are solved.
            warm_start: a previous plan of this capture, to start the first attempt's step 2.
            stretch: when no promising start verifies, try stretched approaches
                (``WindowScreen.stretch_starts``: from within the horizon to a pass of the
                grasp point beyond it; ``window["stretched"]`` says the plan is one).
            stretch_tf_max_s: the t_f bound of a stretched approach, s (None, or below the
                request's ``tf_max_s``: that bound). The next pass can lie farther ahead than
                the request's bound allows a short approach: on the paper's S/C case it comes
                back every ~144 s, so from some phases only a ~70 s approach started within a
                one-revolution horizon reaches it. The short approaches keep the request's
                bounds.
            verdict_iterations: while no step 1 has converged, the search answers
                ``infeasible`` once its step-1 starts have run this many IPOPT iterations in
                all (``window.VERDICT_ITERATIONS``; None: it tries up to
                ``max_attempts`` starts however long they take).

        Returns a solved plan, or (no start verified) the last attempt's plan (``late`` if
        every attempt ran out of time before its start, else ``infeasible``) whose text and
        diagnosis name the reason per band of screened starts and per attempt.
        """
        return search_window(
            self,
            request,
            earliest_start_s=earliest_start_s,
            horizon_s=horizon_s,
            name=name,
            clock=clock,
            lead_s=lead_s,
            finish_s=finish_s,
            time_limit_s=time_limit_s,
            max_attempts=max_attempts,
            warm_start=warm_start,
            tolerances=tolerances,
            should_stop=should_stop,
            progress=progress,
            max_refined_nodes=max_refined_nodes,
            stretch=stretch,
            stretch_tf_max_s=stretch_tf_max_s,
            verdict_iterations=verdict_iterations,
            say=self._say,
        )

    def _solve_and_verify(
        self,
        request: CaptureRequest,
        name: str,
        time_limit_s: float | None,
        guess: Trajectory | None,
        tolerances: VerifyTolerances,
        token: StopToken,
        clock: ProgressClock,
        max_refined_nodes: int = MAX_REFINED_NODES,
        max_starts: int | None = None,
        step1_max_iter: int | None = None,
        step1_first_guess: StateGuessKind | None = None,
        verify_unsolved: bool = True,
        stretched: bool = False,
    ) -> Plan:
        planner = self._planner
        start = time.monotonic()
        nodes = self.settings.stretch_nodes if stretched else self.settings.nodes
        earlier: list[Plan] = []
        while True:
            left = None if time_limit_s is None else max(0.0, time_limit_s - (time.monotonic() - start))
            outcome = planner.solve(
                request,
                time_limit_s=left,
                warm_start=guess,
                should_stop=token.is_set,
                step2_nodes=nodes,
                progress=clock,
                max_starts=max_starts,
                step1_max_iter=step1_max_iter,
                step1_first_guess=step1_first_guess,
                stretched=stretched,
            )
            if token.is_set():
                # cancelled: answer at once, without sampling or verifying what was stopped
                return self._cancelled(request, name, outcome)
            if earlier and not outcome.success:
                # a refinement round that ran out of time (or was cancelled, or failed): the
                # answer is the last converged plan, with its verification
                self._say(f"the refinement on {nodes} nodes did not converge ({outcome.final.solution.status}): keeping {earlier[-1].solve.nodes}")
                return with_earlier_rounds(earlier[-1], earlier[:-1])
            if not outcome.success and not verify_unsolved:
                return unconverged_plan(self.chaser, request, outcome, name)
            clock.stage("verifying")
            samples, verification = sample_and_verify(self._planner, request, outcome, tolerances, self._halvings, self._say)
            if token.is_set():
                return self._cancelled(request, name, outcome)
            plan = assemble_plan(planner.problem, outcome, samples, verification, name, requested_sample_period_s=request.sample_period_s)
            failed = failed_checks(verification)
            refine = outcome.success and bool(failed_checks(verification, Remedy.NODES)) and nodes < max_refined_nodes
            out_of_time = time_limit_s is not None and time.monotonic() - start >= time_limit_s
            if not refine or token.is_set() or out_of_time:
                return with_earlier_rounds(plan, earlier)
            earlier.append(plan)
            nodes = min(max_refined_nodes, math.ceil(REFINE_FACTOR * nodes))
            self._say(f"the solution does not verify ({', '.join(sorted(failed))}): step 2 again on {nodes} nodes")
            # the converged solution of this very request: the barrier starts low (same_start)
            guess = dataclasses.replace(self._trajectory_of(plan, request), converged=True, same_start=True)

    def _cancelled(self, request: CaptureRequest, name: str, outcome: SolveOutcome) -> Plan:
        step = outcome.final
        where = f"the {step.method} ({step.objective_name}) step" if outcome.cancelled else "verification"
        text = f"cancelled during {where}, {outcome.total_s:.2f} s into the solve"
        self._say(text)
        worst = list(step.solution.violations) if outcome.cancelled else []  # where the stopped solve stood
        plan = unsolved_plan(self.chaser, request, PlanStatus.CANCELLED, text, [text, *worst], name, outcome)
        step2 = outcome.step2
        if outcome.cancelled and step2 is not None and step2.solution.iterations > 0:
            sol = step2.solution
            tau = self._planner.nlp(step2.key).transcription.tau
            plan.solver_iterate = (np.asarray(tau, dtype=float) * sol.tf, np.array(sol.X), np.array(sol.U))
        return plan

    def _trajectory_of(self, plan: Plan, request: CaptureRequest) -> Trajectory:
        """``plan`` as a solver start for ``request``: its samples in the OCP's state, the free
        flyer's base measured from the request's start pose (``StateLayout.x_of_samples``)."""
        chaser = self.chaser
        if plan.root_joint != chaser.root_joint or list(plan.joint_names) != chaser.arm_joint_names:
            raise RequestError(
                f"warm_start: the plan is for a {plan.root_joint} chaser with joints {list(plan.joint_names)}, "
                f"this service plans for a {chaser.root_joint} chaser with {chaser.arm_joint_names}"
            )
        layout = self._planner.problem.layout
        ref = layout.reference_of(request.q0)
        start = layout.s_of_q(request.q0, ref)
        X = layout.x_of_samples(plan.base_position, plan.base_orientation, plan.q_arm, plan.v_arm, ref, start)
        return Trajectory(np.asarray(plan.t, dtype=float), X, np.asarray(plan.tau, dtype=float).T, converged=plan.solved)

    def cancel(self) -> None:
        """Stop the running plan at its next solver iteration (its status: ``cancelled``);
        no effect when nothing runs."""
        with self._run_lock:
            if self._running is not None:
                self._running.set()

    def close(self) -> None:
        """Cancel the running plan and refuse every later one (shutdown)."""
        self._closed = True
        self.cancel()
