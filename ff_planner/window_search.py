"""The capture-window search behind ``PlanningService.plan_window`` (its docstring holds the
arguments): screen the starts of a window (``ff_planner.window_screen``), then solve the
promising ones in start order (each after a reach check of the arm, within the clock's
deadline, warm from the last converged or stopped attempt) until one verifies; then stretched
approaches to the grasp point's next pass. While no step 1 has converged, the search stops at
its verdict budget (``window.VERDICT_ITERATIONS`` step-1 iterations in all, counted from the
first attempt, which always runs its starts) and answers infeasible. Times are s after the request's state time.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ff_planner.assemble import unsolved_plan
from ff_planner.errors import RequestError
from ff_planner.plan import Plan
from ff_planner.planner import StateGuessKind, Trajectory, default_tf_guess
from ff_planner.progress import Progress, ProgressSink
from ff_planner.request import CaptureRequest
from ff_planner.status import PlanStatus
from ff_planner.verify import VerifyTolerances
from ff_planner.window import (
    CONTINUE_LEAD_S,
    LATE_LEAD_GROWTH,
    MAX_REACH_CHECKS,
    RATE_NEED_MAX,
    REACH_MISS_M,
    RETRY_STEP_S,
    VERDICT_ITERATIONS,
    StartScreen,
    continued_guess,
    reach_check_tfs,
    request_at,
    stretch_bound,
)
from ff_planner.window_screen import ChaserCoast, screen_starts

if TYPE_CHECKING:
    from ff_planner.service import PlanningService

__all__ = [
    "search_window",
    "attempt_options",
    "MAX_WINDOW_ATTEMPTS",
    "WINDOW_STEP1_STARTS",
    "STEP1_MAX_ITER",
    "WINDOW_STEP1_FIRST_GUESS",
    "FINISH_MARGIN_S",
]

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


def attempt_options(stretched: bool) -> dict[str, Any]:
    """The solver options of a window attempt (``PlanningService.plan`` keywords), for the
    search and for the node's re-plan of a window it found: bounded step-1 starts, the
    reaching guess first, a stretched approach's step 2 (``PlannerSettings.stretch_key``:
    its nodes, clearance rows and deferred between-node bounds), and no sampling or
    verification of a solve that did not converge (the search goes on to its next start)."""
    return {
        "verify_unsolved": False,
        "max_starts": WINDOW_STEP1_STARTS,
        "step1_max_iter": STEP1_MAX_ITER,
        "step1_first_guess": WINDOW_STEP1_FIRST_GUESS,
        "stretched": stretched,
    }


def search_window(
    service: PlanningService,
    request: CaptureRequest,
    *,
    earliest_start_s: float,
    horizon_s: float,
    name: str,
    clock: Callable[[], float] | None,
    lead_s: float,
    finish_s: float,
    time_limit_s: float | None,
    max_attempts: int,
    warm_start: Plan | None,
    tolerances: VerifyTolerances | None,
    should_stop: Callable[[], bool] | None,
    progress: ProgressSink | None,
    max_refined_nodes: int,
    stretch: bool,
    say: Callable[[str], None],
    stretch_tf_max_s: float | None = None,
    verdict_iterations: int | None = VERDICT_ITERATIONS,
) -> Plan:
    """``PlanningService.plan_window`` on ``service`` (see there); ``say`` gets its progress lines."""
    if not (math.isfinite(horizon_s) and horizon_s >= 0):
        raise RequestError(f"window: horizon_s must be finite and >= 0 s, got {horizon_s}")
    if max_attempts < 1:
        raise RequestError(f"window: max_attempts must be >= 1, got {max_attempts}")
    whole = isinstance(verdict_iterations, int) and not isinstance(verdict_iterations, bool)
    if verdict_iterations is not None and not (whole and verdict_iterations >= 1):
        raise RequestError(f"window: verdict_iterations must be an integer >= 1 (or None: no budget), got {verdict_iterations!r}")
    request = request.checked()
    now = (lambda: 0.0) if clock is None else clock
    begun = time.monotonic()
    first = max(float(earliest_start_s), now() + lead_s if clock is not None else 0.0, 0.0)
    max_lead = request.tf_guess_s if request.tf_guess_s is not None else default_tf_guess(request.tf_min_s, request.tf_max_s)
    screen = screen_starts(service.chaser, request, first, horizon_s, max_lead_s=max_lead)
    coast = ChaserCoast(service.chaser, request)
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
    say(f"window: starts {first:.1f}-{first + horizon_s:.1f} s screened in {record['screen_s']:.2f} s: {screen.describe()}")
    budget = _VerdictBudget(verdict_iterations, progress)
    record["verdict_iterations"] = verdict_iterations
    record["verdict_expired"] = False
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
    long_max = stretch_bound(request.tf_max_s, stretch_tf_max_s)
    stretches: list[StartScreen] = []
    if stretch:  # screened again with the stretched bound: a pass beyond the request's bound makes starts "early"
        long_screen = (
            screen
            if long_max <= request.tf_max_s
            else screen_starts(service.chaser, dataclasses.replace(request, tf_max_s=long_max), first, horizon_s, max_lead_s=max_lead)
        )
        stretches = long_screen.stretch_starts(long_max)
    record["stretch_tf_max_s"] = long_max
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
        tf_max = long_max if stretched else request.tf_max_s
        at_start = request_at(request, s, coast.at(s), coast.assumed)
        at_start = dataclasses.replace(at_start, tf_max_s=tf_max, tf_guess_s=cand.tf_guess_s(request.tf_min_s, tf_max))
        if resumed is None:  # a continuation needs none: the stopped attempt's iterate is the evidence
            # the reach check: can the arm put its tool on the grasp point at all from here?
            checked = time.monotonic()
            needs = service.planner.reach_needs(at_start, reach_check_tfs(cand, request.tf_min_s, tf_max))
            miss_tf, miss, _ = min(needs, key=lambda n: n[1]) if needs else (math.nan, math.inf, math.inf)
            near = [n for n in needs if n[1] <= REACH_MISS_M]
            rate = min((n[2] for n in near), default=math.inf)
            reach_checks.append({"start_offset_s": s, "miss_m": miss, "tf_s": miss_tf, "rate_need": rate, "duration_s": time.monotonic() - checked})
            if not near or not rate <= RATE_NEED_MAX:
                why = f"needs {rate:.2f} x the joint rate limits"
                if not near:
                    why = f"misses the grasp point by {miss * 100:.0f} cm (t_f {miss_tf:.2f} s)"
                say(f"window: the start at {s:.2f} s: the reaching guess {why}")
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
            return budget.stops_step1()

        kind = ", a stretched approach to the grasp point's next pass" if stretched else ""
        if resumed is not None:
            assert stopped is not None
            warm = Trajectory(*resumed)
            kind += f", warm from the attempt at {stopped[0]:.2f} s stopped late"
        say(f"window: trying the start at {s:.2f} s (t_f guess {at_start.tf_guess_s:.2f} s{kind})")
        attempt_begun, attempt_clock = time.monotonic(), now()
        try:
            plan = service.plan(
                at_start,
                name=name,
                time_limit_s=left,
                warm_start=warm,
                tolerances=tolerances,
                should_stop=stop,
                progress=budget.sink,
                max_refined_nodes=max_refined_nodes,
                **attempt_options(stretched),
            )
        except RequestError as exc:
            if not stretched or long_max <= request.tf_max_s:
                raise
            # the stretched bound only: e.g. a tumbling target not fitted over its longer window
            say(f"window: the stretched approach from {s:.2f} s cannot be posed: {exc}")
            continue
        if clock is not None and plan.solved and now() > s - finish_s / 2:
            late.set()  # solved, but too near its start to be sent in time
        status = PlanStatus.LATE if late.is_set() else plan.status
        text = f"could no longer be ready before its start ({plan.status_text})" if late.is_set() else plan.status_text
        if budget.expired and not late.is_set():
            worst = [d for d in plan.diagnosis if "violated by" in d][:3]
            status = PlanStatus.INFEASIBLE
            text = f"step 1 stopped at the verdict budget ({verdict_iterations} step-1 iterations in the search) before it converged" + (
                f"; the most violated: {', '.join(worst)}" if worst else ""
            )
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
            say(f"window: the start at {s:.2f} s verified (t_f {plan.tf:.2f} s)")
            return plan
        if plan.status is PlanStatus.CANCELLED and not late.is_set() and not budget.expired:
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
        # the first attempt ran all its step-1 starts: the budget applies from here (it is
        # checked only here: reach checks and refused starts spend no step-1 iteration)
        budget.armed = True
        if budget.spent():
            budget.expired = True
            break
    screen = screen.with_reasons(verdicts)
    record["screen"] = screen.describe()
    tried = "; ".join(f"start {a['start_offset_s']:.2f} s{' (stretched)' if a['stretched'] else ''}: {a['status']}" for a in attempts)
    text = f"no verified capture for starts {first:.1f}-{first + horizon_s:.1f} s: {screen.describe()}" + (f"; attempts: {tried}" if tried else "")
    if attempts and attempts[-1]["status"] == str(PlanStatus.INFEASIBLE):
        text += f"; the last attempt: {attempts[-1]['text']}"  # what blocked it (the solver's most violated rows)
    if passed:
        text += f"; {passed} of the starts worth solving passed by the clock before they could be tried (too late)"
    if len(reach_checks) >= MAX_REACH_CHECKS:
        text += f"; the search stopped after {MAX_REACH_CHECKS} reach checks"
    if budget.expired:
        text += f"; no step 1 converged within the verdict budget ({verdict_iterations} step-1 iterations): the later starts were not tried"
    record["verdict_expired"] = budget.expired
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
    say(f"window: {text}")
    diagnosis = [f"screen: {screen.describe()}"] + [f"start {a['start_offset_s']:.2f} s: {a['status']}: {a['text']}" for a in attempts]
    if last_plan is not None:
        diagnosis += last_plan.diagnosis
        return dataclasses.replace(last_plan, status=status, status_text=text, diagnosis=diagnosis)
    at_first = request_at(request, first, coast.at(first), coast.assumed)
    plan = unsolved_plan(service.chaser, at_first, status, text, diagnosis, name)
    return dataclasses.replace(plan, start_offset_s=first, window=record)


class _VerdictBudget:
    """``VERDICT_ITERATIONS`` for one search: the step-1 iterations counted from the progress
    reports, applied once ``armed`` (after the first attempt), lifted by the first step 1 that
    converges (a step 2 follows it). Starts that run at the same time (one stage, reports
    told apart by ``Progress.start``) cost what the longest of them has run: the budget
    stands for the time the search spends, as when one start runs after the other. ``sink``
    wraps the caller's progress sink (a caller's sink that raises is dropped, as
    ``ff_planner.progress`` says)."""

    def __init__(self, iterations: int | None, progress: ProgressSink | None) -> None:
        self.limit = iterations
        self._done = 0  # the stages that have ended
        self._running: dict[int, int] = {}  # this stage's step-1 iterations, by start
        self.armed = False
        self.expired = False
        self.lifted = iterations is None
        self._stage = ""
        self._caller = progress

    @property
    def used(self) -> int:
        """Step-1 iterations spent so far (concurrent starts: the longest)."""
        return self._done + max(self._running.values(), default=0)

    def sink(self, report: Progress) -> None:
        if report.stage.startswith("step 2") and self._stage == "step 1":
            self.lifted = True  # step 2 from step 1's solution: that step 1 converged
        if report.iteration == 0:  # a stage begins: the last one's iterations are spent
            self._done, self._running = self.used, {}
        self._stage = report.stage
        if report.stage == "step 1" and report.iteration > 0:
            self._running[report.start] = max(self._running.get(report.start, 0), report.iteration)
        if self._caller is not None:
            try:
                self._caller(report)
            except Exception:  # noqa: BLE001 - dropped for the rest of the search, as a plan drops it
                self._caller = None

    def spent(self) -> bool:
        """The budget is used up (and still applies): begin no further start."""
        return self.armed and not self.lifted and self.limit is not None and self.used >= self.limit

    def stops_step1(self) -> bool:
        """Stop the running solve: a step 1 that has used up the budget (marks it expired)."""
        if self._stage == "step 1" and self.spent():
            self.expired = True
            return True
        return False
