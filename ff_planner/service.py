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

from ff_planner.assemble import assemble_plan, unsolved_plan
from ff_planner.chaser_state import momentum_of
from ff_planner.errors import RequestError, ServiceClosed
from ff_planner.model.robot import Chaser, RootJoint, load_chaser
from ff_planner.ocp.nlp_cache import NLPCache
from ff_planner.plan import Plan
from ff_planner.planner import Planner, SolveOutcome, StateGuessKind, Trajectory, default_tf_guess
from ff_planner.prechecks import check_plane, infeasibility, plane_projection
from ff_planner.progress import ProgressClock, ProgressSink
from ff_planner.request import CaptureRequest
from ff_planner.sampling import Samples, sample_count, sample_solution, solution_torque
from ff_planner.settings import METHODS, NLPKey, PlannerSettings
from ff_planner.status import PlanStatus
from ff_planner.transcription import get_transcription
from ff_planner.verify import Remedy, Verification, VerifyTolerances, verify_plan
from ff_planner.window import (
    CONTINUE_LEAD_S,
    LATE_LEAD_GROWTH,
    MAX_REACH_CHECKS,
    MAX_WINDOW_S,
    RATE_NEED_MAX,
    REACH_MISS_M,
    RETRY_STEP_S,
    continued_guess,
    reach_check_tfs,
    request_at,
)
from ff_planner.window_screen import ChaserCoast, screen_starts

__all__ = ["PlanningService", "Reconfiguration", "PlannerSettings", "METHODS", "MIN_SAMPLE_PERIOD_S"]

MIN_SAMPLE_PERIOD_S = 0.001
"""The service halves a plan's sample spacing no further than this (``PlanningService.plan``),
s: from the default 10 ms, the finest is 1.25 ms."""
MAX_REPLAY_HALVINGS = 3
"""At most this many halvings of the sample spacing per densification round (``replay_halvings``)."""
REPLAY_SAFETY = 1.5
"""``replay_halvings`` aims at 1 / this of each failed file-replay check's bound."""


def _failed(verification: Verification, remedy: Remedy | None = None) -> set[str]:
    """The names of the failed checks (whose ``Check.remedy`` is ``remedy``, if given): the
    checks say themselves what mends them (more nodes, denser samples, nothing)."""
    return {c.name for c in verification.checks if not c.passed and (remedy is None or c.remedy is remedy)}


REFINE_FACTOR = 1.5
MAX_REFINED_NODES = 60
"""Step 2 is re-solved on up to this many nodes when the solution checks fail."""
MAX_WINDOW_ATTEMPTS = 4
"""A window search solves at most this many starts (``plan_window``). Measured: on the
paper's S/C case described at D = 5-70 s before its start, the first attempt verified; on
random planar geometries whose window IPOPT proves infeasible from every start and t_f guess
(5 starts unbounded, 15-35 s each), every attempt fails, 4-5 s each on a loaded machine."""
WINDOW_STEP1_STARTS = 2
"""Step 1's starts per attempted start of a window search: the chaser's own state guess and
the other one, at the start's t_f guess (a later start is the search's next try)."""
STEP1_MAX_ITER = 150
"""IPOPT iterations of one step-1 start of a window attempt: step 1 of a start that solves
took 20-60 on the paper's S/C target (20 nodes, about 10 ms each); proving a far phase
infeasible took IPOPT 190-700."""
WINDOW_STEP1_FIRST_GUESS: StateGuessKind = "reaching"
"""A window attempt's step 1 starts from the reaching guess, the coasting one second (a plan
outside a window search starts from the chaser's own, ``ff_planner.planner``). Measured with
the planar chaser, 20 step-1 nodes, at most 150 iterations per start: on the streaming demo's
S/C truth, 21 starts of its window (t_f 3.8-7.8 s) took median 43 / max 136 iterations from
reaching first, 64 / 235 from coasting first (six coasting starts stalled at the budget; the
node then missed the window); on the perturbed paper family (``tools/window_study.py``), 23
starts at and after the found ones, 23 / 43 against 20 / 48; every start solved either way."""
FINISH_MARGIN_S = 0.8
"""A live plan's solve is stopped this long before its start: sampling, verification and
sending take about this (``plan_window``), s."""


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
        self._planner = Planner(chaser, settings or PlannerSettings(), progress=progress, nlp_cache=nlp_cache)
        self.tolerances = tolerances or VerifyTolerances()
        self._lock = threading.Lock()
        """Held while planning or reconfiguring: one at a time."""
        self._run_lock = threading.Lock()
        self._running: _StopToken | None = None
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
    def warm_up(self) -> float:
        """Build the NLPs of the current settings, step 2's fallback included (a no-op once
        built); returns the seconds spent building."""
        with self._lock:
            return self._build()[1]

    def _build(self, fallback: bool = True) -> tuple[tuple[NLPKey, ...], float]:
        """Build what ``warm_up`` does; without ``fallback``, only the two steps (a plan with
        no warm-up loads step 2's fallback only if it needs it: 2.8 s that one CLI plan of a
        converging shooting step 2 does not spend)."""
        planner = self._planner
        keys = self.settings.keys if fallback else (self.settings.step1_key, self.settings.step2_key)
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
                self._planner.drop_unused()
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
        tolerances: VerifyTolerances | None = None,
        should_stop: Callable[[], bool] | None = None,
        progress: ProgressSink | None = None,
        max_refined_nodes: int = MAX_REFINED_NODES,
        max_starts: int | None = None,
        step1_max_iter: int | None = None,
        step1_first_guess: StateGuessKind | None = None,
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
            check_plane(self.chaser, request)
            for note in plane_projection(self.chaser, request):
                self._say(note)
            findings = infeasibility(self.chaser, request)
            if findings:
                text = "; ".join(str(f) for f in findings)
                self._say(f"not solved: {text}")
                return unsolved_plan(self.chaser, request, PlanStatus.INFEASIBLE, text, [str(f) for f in findings], name)
            self._build(fallback=False)
            token = _StopToken(should_stop)
            with self._run_lock:
                self._running = token
                if self._closed:  # closed while the NLPs were built
                    token.set()
            try:
                return self._solve_and_verify(
                    request,
                    name,
                    time_limit_s,
                    guess,
                    tolerances or self.tolerances,
                    token,
                    clock,
                    max_refined_nodes,
                    max_starts,
                    step1_max_iter,
                    step1_first_guess,
                )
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

        Returns a solved plan, or (no start verified) the last attempt's plan (``late`` if
        every attempt ran out of time before its start, else ``infeasible``) whose text and
        diagnosis name the reason per band of screened starts and per attempt.
        """
        if not (math.isfinite(horizon_s) and horizon_s >= 0):
            raise RequestError(f"window: horizon_s must be finite and >= 0 s, got {horizon_s}")
        if max_attempts < 1:
            raise RequestError(f"window: max_attempts must be >= 1, got {max_attempts}")
        request = request.checked()
        now = (lambda: 0.0) if clock is None else clock
        begun = time.monotonic()
        first = max(float(earliest_start_s), now() + lead_s if clock is not None else 0.0, 0.0)
        max_lead = request.tf_guess_s if request.tf_guess_s is not None else default_tf_guess(request.tf_min_s, request.tf_max_s)
        screen = screen_starts(self.chaser, request, first, horizon_s, max_lead_s=max_lead)
        coast = ChaserCoast(self.chaser, request)
        record: dict[str, object] = {
            "earliest_start_s": first,
            "lead_s": float(lead_s),
            "horizon_s": float(horizon_s),
            "screened_starts": len(screen.starts),
            "start_step_s": screen.starts[1].offset_s - screen.starts[0].offset_s if len(screen.starts) > 1 else 0.0,
            "screen": screen.describe(),
            "screen_s": time.monotonic() - begun,
            "attempts": [],
        }
        attempts: list[dict[str, object]] = record["attempts"]  # type: ignore[assignment]
        self._say(f"window: starts {first:.1f}-{first + horizon_s:.1f} s screened in {record['screen_s']:.2f} s: {screen.describe()}")
        last_plan: Plan | None = None
        warm: Plan | Trajectory | None = warm_start
        stopped: tuple[float, bool, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None  # a late attempt's (start, stretched, iterate)
        next_allowed = -math.inf
        all_late = True
        passed = 0
        lead = float(lead_s)  # grows when an attempt is stopped late (see lead_s)
        reach_checks: list[dict[str, float]] = []
        record["reach_checks"] = reach_checks
        verdicts: dict[float, str] = {}  # starts the search itself ruled out ("arm short")
        shadow: str | None = None  # the verdict on the last start ruled out, for those it skips
        # the promising starts in start order, then stretched approaches (the module text of
        # ff_planner.window): the grasp point's next pass beyond the horizon, reached from within it
        stretches = screen.stretch_starts(request.tf_max_s) if stretch else []
        record["stretch_starts"] = [c.offset_s for c in stretches]
        record["stretched"] = False
        candidates = [(c, False) for c in screen.promising] + [(c, True) for c in stretches]
        for cand, stretched in candidates:
            if len(attempts) >= max_attempts or len(reach_checks) >= MAX_REACH_CHECKS or (should_stop is not None and should_stop()):
                break
            s = cand.offset_s
            if not stretched and s < next_allowed:
                if shadow is not None:
                    verdicts[s] = shadow
                continue
            shadow = None
            # the continuation of an attempt stopped late: its iterate, retimed to this start
            resumed = None if stopped is None or stopped[1] != stretched else continued_guess(stopped[2], s - stopped[0], request.tf_min_s)
            needed = CONTINUE_LEAD_S if resumed is not None else lead
            if clock is not None and now() + max(needed, finish_s) > s:
                passed += 1  # the clock has passed it: it could not be ready before it
                continue
            left = None if time_limit_s is None else time_limit_s - (time.monotonic() - begun)
            if left is not None and left <= 0:
                break
            at_start = request_at(request, s, coast.at(s), coast.assumed)
            at_start = dataclasses.replace(at_start, tf_guess_s=cand.tf_guess_s(request.tf_min_s, request.tf_max_s))
            if resumed is None:  # a continuation needs none: the stopped attempt's iterate is the evidence
                # the reach check: can the arm put its tool on the grasp point at all from here?
                checked = time.monotonic()
                needs = self._planner.reach_needs(at_start, reach_check_tfs(cand, request.tf_min_s, request.tf_max_s))
                miss_tf, miss, _ = min(needs, key=lambda n: n[1]) if needs else (math.nan, math.inf, math.inf)
                near = [n for n in needs if n[1] <= REACH_MISS_M]
                rate = min((n[2] for n in near), default=math.inf)
                reach_checks.append(
                    {"start_offset_s": s, "miss_m": miss, "tf_s": miss_tf, "rate_need": rate, "duration_s": time.monotonic() - checked}
                )
                if not near or not rate <= RATE_NEED_MAX:
                    why = f"needs {rate:.2f} x the joint rate limits"
                    if not near:
                        why = f"misses the grasp point by {miss * 100:.0f} cm (t_f {miss_tf:.2f} s)"
                    self._say(f"window: the start at {s:.2f} s: the reaching guess {why}")
                    verdicts[s] = shadow = "arm short" if not near else "arm slow"
                    next_allowed = s + RETRY_STEP_S
                    continue
            late = threading.Event()

            def stop(s: float = s, late: threading.Event = late) -> bool:
                if should_stop is not None and should_stop():
                    return True
                if clock is not None and now() > s - finish_s:
                    late.set()
                    return True
                return False

            kind = ", a stretched approach to the grasp point's next pass" if stretched else ""
            if resumed is not None:
                assert stopped is not None
                warm = Trajectory(*resumed)
                kind += f", warm from the attempt at {stopped[0]:.2f} s stopped late"
            self._say(f"window: trying the start at {s:.2f} s (t_f guess {at_start.tf_guess_s:.2f} s{kind})")
            attempt_begun, attempt_clock = time.monotonic(), now()
            plan = self.plan(
                at_start,
                name=name,
                time_limit_s=left,
                warm_start=warm,
                tolerances=tolerances,
                should_stop=stop,
                progress=progress,
                max_refined_nodes=max_refined_nodes,
                max_starts=WINDOW_STEP1_STARTS,
                step1_max_iter=STEP1_MAX_ITER,
                step1_first_guess=WINDOW_STEP1_FIRST_GUESS,
            )
            if clock is not None and plan.solved and now() > s - finish_s / 2:
                late.set()  # solved, but too near its start to be sent in time
            status = PlanStatus.LATE if late.is_set() else plan.status
            text = f"could no longer be ready before its start ({plan.status_text})" if late.is_set() else plan.status_text
            attempts.append(
                {
                    "start_offset_s": s,
                    "status": str(status),
                    "text": text,
                    "tf_guess_s": at_start.tf_guess_s,
                    "stretched": stretched,
                    "continued_from_s": stopped[0] if resumed is not None and stopped is not None else None,
                    "duration_s": time.monotonic() - attempt_begun,
                    "clock_begun_s": attempt_clock if clock is not None else None,
                }
            )
            plan = dataclasses.replace(plan, start_offset_s=s, window=record)
            if plan.solved and not late.is_set():
                record["screen"] = screen.with_reasons(verdicts).describe()
                record["stretched"] = stretched
                self._say(f"window: the start at {s:.2f} s verified (t_f {plan.tf:.2f} s)")
                return plan
            if plan.status is PlanStatus.CANCELLED and not late.is_set():
                return plan  # the caller's stop or cancel: answer at once
            all_late = all_late and late.is_set()
            if late.is_set() and clock is not None:
                lead = max(lead, LATE_LEAD_GROWTH * (now() - attempt_clock) + finish_s)
                record["lead_s"] = lead
            last_plan = plan
            # a converged step 2 that did not verify is a good start for the next start; so is
            # the last iterate of a step 2 stopped late (continued_guess)
            warm = plan if plan.status is PlanStatus.VERIFICATION_FAILED else None
            # (once: a continuation stopped late again is not continued, CONTINUE_LEAD_S)
            iterate = plan.solver_iterate if late.is_set() and resumed is None else None
            stopped = (s, stretched, iterate) if iterate is not None else None
            next_allowed = s + RETRY_STEP_S
        screen = screen.with_reasons(verdicts)
        record["screen"] = screen.describe()
        tried = "; ".join(f"start {a['start_offset_s']:.2f} s{' (stretched)' if a['stretched'] else ''}: {a['status']}" for a in attempts)
        text = f"no verified capture for starts {first:.1f}-{first + horizon_s:.1f} s: {screen.describe()}" + (
            f"; attempts: {tried}" if tried else ""
        )
        if passed:
            text += f"; {passed} of the starts worth solving passed by the clock before they could be tried (too late)"
        if len(reach_checks) >= MAX_REACH_CHECKS:
            text += f"; the search stopped after {MAX_REACH_CHECKS} reach checks"
        record["passed_by_clock"] = passed
        late_only = (attempts and all_late) or (passed and not attempts)
        status = PlanStatus.LATE if late_only else PlanStatus.INFEASIBLE
        # the most telling outcome among the attempts leads the answer: a solution that failed
        # a check, then the time limit, then lateness; else the screen's and solver's infeasibility
        for kind in (PlanStatus.VERIFICATION_FAILED, PlanStatus.TIMEOUT):
            telling = [a for a in attempts if a["status"] == str(kind)]
            if telling:
                status = kind
                text = f"{telling[-1]['text']} (start {telling[-1]['start_offset_s']:.2f} s); {text}"
                break
        out_of_time = time_limit_s is not None and time.monotonic() - begun >= time_limit_s
        if out_of_time and status is PlanStatus.INFEASIBLE:
            status = PlanStatus.TIMEOUT
            text = f"solver time limit reached ({time_limit_s:g} s) in the window search; {text}"
        self._say(f"window: {text}")
        diagnosis = [f"screen: {screen.describe()}"] + [f"start {a['start_offset_s']:.2f} s: {a['status']}: {a['text']}" for a in attempts]
        if last_plan is not None:
            diagnosis += last_plan.diagnosis
            return dataclasses.replace(last_plan, status=status, status_text=text, diagnosis=diagnosis)
        at_first = request_at(request, first, coast.at(first), coast.assumed)
        plan = unsolved_plan(self.chaser, at_first, status, text, diagnosis, name)
        return dataclasses.replace(plan, start_offset_s=first, window=record)

    def _solve_and_verify(
        self,
        request: CaptureRequest,
        name: str,
        time_limit_s: float | None,
        guess: Trajectory | None,
        tolerances: VerifyTolerances,
        token: _StopToken,
        clock: ProgressClock,
        max_refined_nodes: int = MAX_REFINED_NODES,
        max_starts: int | None = None,
        step1_max_iter: int | None = None,
        step1_first_guess: StateGuessKind | None = None,
    ) -> Plan:
        planner = self._planner
        start = time.monotonic()
        nodes = self.settings.nodes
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
            )
            if token.is_set():
                # cancelled: answer at once, without sampling or verifying what was stopped
                return self._cancelled(request, name, outcome)
            if earlier and not outcome.success:
                # a refinement round that ran out of time (or was cancelled, or failed): the
                # answer is the last converged plan, with its verification
                self._say(f"the refinement on {nodes} nodes did not converge ({outcome.final.solution.status}): keeping {earlier[-1].solve.nodes}")
                return _with_earlier_rounds(earlier[-1], earlier[:-1])
            clock.stage("verifying")
            samples, verification = self._sample_and_verify(request, outcome, tolerances)
            if token.is_set():
                return self._cancelled(request, name, outcome)
            plan = assemble_plan(planner.problem, outcome, samples, verification, name, requested_sample_period_s=request.sample_period_s)
            failed = _failed(verification)
            refine = outcome.success and bool(_failed(verification, Remedy.NODES)) and nodes < max_refined_nodes
            out_of_time = time_limit_s is not None and time.monotonic() - start >= time_limit_s
            if not refine or token.is_set() or out_of_time:
                return _with_earlier_rounds(plan, earlier)
            earlier.append(plan)
            nodes = min(max_refined_nodes, math.ceil(REFINE_FACTOR * nodes))
            self._say(f"the solution does not verify ({', '.join(sorted(failed))}): step 2 again on {nodes} nodes")
            guess = self._trajectory_of(plan, request)

    def _cancelled(self, request: CaptureRequest, name: str, outcome: SolveOutcome) -> Plan:
        step = outcome.final
        where = f"the {step.method} ({step.objective_name}) step" if outcome.cancelled else "verification"
        text = f"cancelled during {where}, {outcome.total_s:.2f} s into the solve"
        self._say(text)
        plan = unsolved_plan(self.chaser, request, PlanStatus.CANCELLED, text, [text], name, outcome)
        step2 = outcome.step2
        if outcome.cancelled and step2 is not None and step2.solution.iterations > 0:
            sol = step2.solution
            tau = self._planner.nlp(step2.key).transcription.tau
            plan.solver_iterate = (np.asarray(tau, dtype=float) * sol.tf, np.array(sol.X), np.array(sol.U))
        return plan

    def _sample_and_verify(self, request: CaptureRequest, outcome: SolveOutcome, tolerances: VerifyTolerances) -> tuple[Samples, Verification]:
        """Sample ``outcome`` and verify it, halving the sample spacing (down to
        ``MIN_SAMPLE_PERIOD_S``) while a file-replay check of a converged solution fails.

        The spacing starts as many halvings below the requested period as the last verified
        plan of the same transcription and requested period needed (``_halvings``): plans of
        one capture need the same (the S/C case 2.5 ms from 10 ms), and each failed round cost
        a live plan 0.2-0.4 s before its answer (measured in the node: 10 ms 0.2 s, 5 ms
        0.4 s, then 2.5 ms verified 0.7 s). It never starts coarser than that, so a file is at
        most as dense as the last one's; halvings stay powers of two of the request."""
        planner = self._planner
        q0 = np.asarray(planner.problem.configuration(outcome.x0, outcome.p_target).full()).ravel()
        tf = outcome.final.solution.tf
        memory = (outcome.final.method, outcome.final.nodes, float(request.sample_period_s))
        period = _halved(float(request.sample_period_s), self._halvings.get(memory, 0))
        begun = time.monotonic()
        rounds = 0
        while True:
            round_begun = time.monotonic()
            rounds += 1
            n = sample_count(tf, period)
            samples = sample_solution(planner.problem, outcome, n)
            verification = verify_plan(
                self.chaser,
                outcome.target,
                q0,
                outcome.v0,
                samples,
                tolerances,
                request.limits(self.chaser),
                tau_of_t=solution_torque(outcome),
                momentum0=None if request.v0 is None else momentum_of(self.chaser, q0, outcome.v0),
            )
            # Fast torque features (saturated torques, short manoeuvres) need denser samples
            # for the file to replay under linear interpolation: refine, the spacing stays
            # uniform and below the requested period. Densified too where a solution check
            # fails with a file-replay one: the re-simulation's steps are aligned with the
            # samples, so denser samples integrate the solution's own interpolant more
            # finely as well (measured: hp_radau, 60 nodes, S/C case: the angular rate at
            # contact fails, over 0.05 deg/s, on 10 ms steps and passes, 0.02 deg/s, on 5 ms).
            # A shooting plan's samples are its torques' motion (``sampling.integrated_states``),
            # not an interpolant: when a check of that motion fails as well, denser samples
            # cannot mend it (measured: a perturbed S/C capture whose joint rate bulged over its
            # limit went through three halvings, 1.25 ms and ~10 s, per refinement round).
            replay_fails = _failed(verification, Remedy.SAMPLES)
            motion_fails = get_transcription(outcome.final.method, outcome.final.nodes).integrates and bool(_failed(verification) - replay_fails)
            if not outcome.success or not replay_fails or motion_fails or period / 2 < MIN_SAMPLE_PERIOD_S:
                if outcome.success and verification.passed:
                    self._halvings[memory] = round(math.log2(request.sample_period_s / period))
                verdict = "verified" if verification.passed else f"not verified ({', '.join(sorted(_failed(verification)))})"
                spacing = f"{1000 * tf / (n - 1):.3g} ms"
                self._say(f"sampled every {spacing} and {verdict} in {time.monotonic() - begun:.2f} s ({rounds} round{'s' if rounds > 1 else ''})")
                return samples, verification
            period = _halved(period, replay_halvings(verification, replay_fails))
            while sample_count(tf, period) == n and period / 2 >= MIN_SAMPLE_PERIOD_S:
                period /= 2  # a short plan's MIN_SAMPLES are closer than the period: halve on
            replay = ", ".join(sorted(replay_fails))
            took = time.monotonic() - round_begun
            self._say(f"the plan file does not replay at this spacing ({replay}; {took:.2f} s): sampling every {1000 * period:.3g} ms")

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
        X = layout.x_of_samples(plan.base_position, plan.base_orientation, plan.q_arm, plan.v_arm, ref)
        return Trajectory(np.asarray(plan.t, dtype=float), X, np.asarray(plan.tau, dtype=float).T)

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


def _halved(period_s: float, times: int) -> float:
    """``period_s`` halved ``times`` times, but never below ``MIN_SAMPLE_PERIOD_S``, s."""
    for _ in range(times):
        if period_s / 2 < MIN_SAMPLE_PERIOD_S:
            break
        period_s /= 2
    return period_s


def replay_halvings(verification: Verification, failed: set[str]) -> int:
    """How many halvings of the sample spacing the failed file-replay checks ``failed`` call
    for, 1 to ``MAX_REPLAY_HALVINGS``: the file replay's deviation from the solution shrinks
    as h^2 with the spacing h (linear torques; measured 4-10x per halving on the S/C case), so
    a check over its bound by a ratio r needs log_4(``REPLAY_SAFETY`` r) halvings. The ratio is
    value / tolerance for the distances; for a limit check along the file replay, its excess
    over the solution's own re-simulated margin to the limit (the NLP keeps 0.5 % inside:
    the replay may use that much), (replay - solution) / (tolerance - solution).

    Measured on a short (t_f 3.9 s) plan at the joint rate limit, from 10 ms: path 6.9 mm of
    1 mm, rate excess 2.5 % over a 0.4 % margin: 2 halvings (was two rounds, 10 and 5 ms,
    before the 2.5 ms one that verified)."""
    ratios = []
    for name in failed:
        c = verification.check(name)
        if name.endswith(" (file replay)") and "limit" in name:
            try:
                own = verification.check(name.replace(" (file replay)", " (re-simulated)"))
            except KeyError:
                ratios.append(4.0)
                continue
            margin = c.tolerance - own.value
            ratios.append((c.value - own.value) / margin if margin > 0 else 4.0)
        else:
            ratios.append(c.value / c.tolerance if c.tolerance > 0 else 4.0)
    worst = max(ratios, default=4.0)
    if not (math.isfinite(worst) and worst > 1.0):
        return 1
    return int(min(MAX_REPLAY_HALVINGS, max(1, math.ceil(math.log(REPLAY_SAFETY * worst, 4)))))


class _StopToken:
    """The running plan's stop flag: set by ``cancel``/``close``, or the caller's
    ``should_stop`` says so."""

    def __init__(self, should_stop: Callable[[], bool] | None) -> None:
        self._event = threading.Event()
        self._should_stop = should_stop

    def set(self) -> None:
        self._event.set()

    def is_set(self) -> bool:
        if self._event.is_set():
            return True
        if self._should_stop is not None and self._should_stop():
            self._event.set()
            return True
        return False


def _with_earlier_rounds(plan: Plan, earlier: list[Plan]) -> Plan:
    """``plan`` with the solve times and iterations of the refinement rounds before it added
    to its statistics (and their node counts listed)."""
    if not earlier:
        return plan
    s = plan.solve
    before = [p.solve for p in earlier]
    solve = dataclasses.replace(
        s,
        step1_s=sum(b.step1_s for b in before if math.isfinite(b.step1_s)) + (s.step1_s if math.isfinite(s.step1_s) else 0.0),
        step2_s=sum(b.step2_s for b in before) + s.step2_s,
        total_s=sum(b.total_s for b in before) + s.total_s,
        iterations=sum(b.iterations for b in before) + s.iterations,
        refinements=tuple(b.nodes for b in before),
    )
    return dataclasses.replace(plan, solve=solve)
