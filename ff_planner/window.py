"""Capture windows: the earliest start at which a capture can be planned (issue #22).

A tumbling target's grasp point is within the chaser's reach during a small part of each
revolution. A request describes the target and the chaser at its state time (t = 0 of the
request); a *start offset* s >= 0 is a candidate manoeuvre start s seconds later:

* the target moved on torque-free (``TargetMotion.retimed``);
* the chaser moved on as momentum conservation moves it with its arm held
  (``ff_planner.chaser_state.propagate``): the measured chaser (``request.v0`` given) from its
  state at t = 0; the assumed chaser (``v0`` None: arm at rest, base pre-loaded with -L_t at
  t = 0, Eq. 12) coasting rigidly with that pre-load.

``screen_starts`` checks every candidate on a grid with bounds that cost microseconds per
start, computed once on a grid of contact times (``CONTACT_STEP_S``) over the whole window:

* reach: the grasp point g(t) at a contact time t in [s + tf_min, s + tf_max] within
  R_max (``ff_planner.prechecks.reach_bound``) of the chaser's centre of mass
  c(t) = c(0) + t P / M (P: the chaser's linear momentum, M its mass);
* grasp speed and rate: |dg/dt| and |w_t| at that contact time within what the joint rate
  limits allow (``ff_planner.prechecks.tool_speed_bounds``);
* the arm facing the grasp point (a heuristic, not a bound): the grasp point within the
  arm's reach from its shoulder (``ff_planner.prechecks.arm_reach``) plus
  ``SHOULDER_SLACK_M``, the shoulder where the coasting chaser has it then (the base's own
  rotation can turn the arm away from a grasp point that is in reach of the centre of mass);
* the aim: in the first run of contact times that pass, the one at which the grasp point is
  nearest the chaser's centre of mass (deepest inside the bound); the lead l(s) = aim - s.
  A start whose lead exceeds ``max_lead_s`` would spend most of its manoeuvre waiting for
  the grasp point, which a later start reaches with a shorter one: such starts are "early"
  and left to the later ones (a documented choice: the search finds the earliest start
  whose manoeuvre is not mostly a wait), unless those later ones lie beyond the horizon:
  then the last early starts within it are tried as *stretched* approaches, t_f up to
  tf_max reaching that later pass (``WindowScreen.stretch_starts``), after the others
  failed. A start whose aim is less than tf_min after it
  chases a receding grasp point: it is tried (half way to where the grasp point leaves the
  bounds) unless that is less than ``RECEDING_SPAN_S`` beyond tf_min ("past").

The starts that pass are solved in start order (``PlanningService.plan_window``), each
after the full prechecks of its own request (collision at the start and the swept volume,
``ff_planner.prechecks.infeasibility``), from a t_f guess that reaches the first contact in
reach at its aim (``StartScreen.tf_guess_s``), with a bounded multi-start, warm-started from the step 2
of the attempt before when it converged; an attempt that fails moves the next one on by at
least ``RETRY_STEP_S``. Before its attempt a start gets the *reach check*
(``Planner.reach_miss``, ~0.1 s): the arm moved smoothly to the grasp pose, the base's
reaction included, must bring the tool within ``REACH_MISS_M`` of the grasp point at one of
a few t_f (``reach_check_tfs``), and its joints must make the travel to that pose within
their rate limits (``Planner.reach_needs``: at most ``RATE_NEED_MAX`` of the limit on average);
a start that fails it is "arm short" (or "arm slow") and the next one checked is
``RETRY_STEP_S`` later, without an IPOPT attempt. Where no start passes, the answer names the reason per band of
starts (``WindowScreen.bands``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ff_planner.chaser_state import ChaserState
from ff_planner.errors import RequestError
from ff_planner.request import CaptureRequest

__all__ = [
    "stretch_bound",
    "DEFAULT_STRETCH_TF_MAX_S",
    "VERDICT_ITERATIONS",
    "StartScreen",
    "WindowScreen",
    "request_at",
    "start_grid_step",
    "revolution_s",
    "window_horizon_s",
    "live_horizon_s",
    "CONTACT_STEP_S",
    "MAX_START_STEP_S",
    "START_STEP_DEG",
    "RETRY_STEP_S",
    "MAX_WINDOW_S",
    "REACH_MISS_M",
    "MAX_REACH_CHECKS",
    "LATE_LEAD_GROWTH",
    "CONTINUE_LEAD_S",
    "CONTINUE_MAX_SHIFT",
    "continued_guess",
    "STRETCH_ATTEMPTS",
    "STRETCH_SPACING_S",
    "STRETCH_TF_MARGIN_S",
    "reach_check_tfs",
]

CONTACT_STEP_S = 0.05
"""Spacing of the contact times at which the screening bounds are evaluated, s."""
MAX_START_STEP_S = 0.5
"""Largest spacing of the screened starts, s."""
START_STEP_DEG = 2.0
"""The target turns at most this much between two screened starts, deg."""
RECEDING_SPAN_S = 2.0
"""A start chasing a receding grasp point is tried if it stays admissible this long beyond
tf_min after the start, s."""
SHOULDER_SLACK_M = 0.5
"""The grasp point may be this much farther from the arm's shoulder (on the coasting chaser)
than the arm reaches: the base turns during the manoeuvre. A heuristic, measured on the
paper's S/C case: where captures exist the grasp point is 2.78-3.2 m from the shoulder (the
arm reaches 3.0 m); one target revolution later the base has turned 181 deg, it is 4.06 m
or more, and no start solved there (t_f guesses 8-40 s)."""
SHOULDER_STEP_S = 0.25
"""The RK4 step of the shoulder's track for the screen, s."""
LOOK_BACK_S = 30.0
"""The contact grid starts this long before the first admissible contact, s."""
DEFAULT_STRETCH_TF_MAX_S = 90.0
"""The t_f bound of a stretched approach by default, s: the node's ``stretch_tf_max_s``
(config/ff_planner.yaml) and ``ff-planner plan --stretch-tf-max``."""
RETRY_STEP_S = 1.0
"""After a failed attempt, the next attempted start is at least this much later, s."""
MAX_WINDOW_S = 120.0
"""The longest window the node searches by default, s (see ``window_horizon_s``)."""
REACH_MISS_M = 0.25
"""A start whose reaching guess (``Planner.reach_miss``: the arm moved smoothly to the grasp
pose, the base's reaction included) leaves the tool farther than this from the grasp point
at every t_f tried is "arm short" and not solved, m. A heuristic, measured (min over the
t_f tried): the bundled cases where captures exist (paper S/C at 8 phases, paper Vega and the
three 3D scenarios at 3 phases each) 0.0-9.0 cm; a made-up 600 kg box whose starts all
passed the screen and none solved (4 attempts, 8 step-1 starts) 1.4-3.3 m."""
RATE_NEED_MAX = 1.0
"""A t_f of the reach check counts only if the reaching guess's joint travel to its grasp pose
is at most this fraction of what the rate limits cover in t_f (``Planner.reach_needs``): above
1 even a joint at its limit throughout cannot make it. Measured on the streaming demo's S/C
truth (rate limits 15 deg/s): starts up to the phase D solve (t_f 3.8-7.8 s, contact ~D + 3.7 s),
starts from D + 0.4 s on are infeasible after 5-9 s of IPOPT each; the travel needs 1.02-1.33
of the limits at every t_f within the reach miss from D + 0.8 s on, and 0.59-0.93 up to D."""
REACH_CHECK_TF_S = (0.0, -1.5, 1.5, 3.0)
"""The t_f tried by the reach check: the start's t_f guess plus these, clipped to the bounds, s."""
LATE_LEAD_GROWTH = 2.0
"""After an attempt stopped late, having had d s, the next attempt's start is at least this x d
plus the finish margin after the clock (``PlanningService.plan_window``). Seen in the node on
the paper's S/C target with the window 6 s ahead: three attempts in a row, each begun ~3.1 s
before its start (the 3 s allowance), each stopped after 2.3 s, the window missed and the next
one 113 s later."""
CONTINUE_LEAD_S = 3.0
"""An attempt stopped late in its step 2 leaves its last iterate (``Plan.solver_iterate``): the
next start of the same kind is warm-started from it, retimed to reach the same contact time
(``continued_guess``), without a reach check, and is begun if this long is left before it
(instead of the grown lead of ``LATE_LEAD_GROWTH``), s. Of it, the prechecks take ~0.4 s and
the finish margin 0.8 s; a warm step 2 near its solution needs ~10-20 iterations (~0.1 s
each for the S/C chaser's 30 nodes on this machine). Measured in the node on the streaming
demo's truth at D = 9 s: with 2 s, two continuations in a row were stopped after 1.0 and 0.8 s;
with 3 s, after 1.8 and 1.9 s (~18 iterations each, the start 2.4 s on, unconverged): so an
attempt is continued once, and a continuation stopped late is followed by the grown lead."""
CONTINUE_MAX_SHIFT = 0.5
"""... provided the next start is at most this fraction of the stopped iterate's t_f later
(farther on, the stopped path is no better a guess than the cold pipeline's)."""
MAX_REACH_CHECKS = 40
"""A window search runs at most this many reach checks (~0.1 s each), then stops."""
STRETCH_ATTEMPTS = 2
"""At most this many stretched approaches are tried per window search (``WindowScreen.stretch_starts``)."""
STRETCH_SPACING_S = 4.0
"""Two stretched approaches tried are at least this far apart in start, s."""
STRETCH_TF_MARGIN_S = 5.0
"""A stretched approach is tried only where its aim is at least this far inside tf_max, s.
Measured on the streaming demo's S/C truth: from t_f guesses clipped to the 60 s bound (the
aim beyond it) step 1 stopped at its 150-iteration budget twice (7 s for nothing); from 50.9,
53.4 and 55.4 s it solved."""
VERDICT_ITERATIONS = 150
"""The verdict budget: while no step 1 of a search has converged, the search answers
``infeasible`` once its step-1 starts have run this many IPOPT iterations in all (one
start's budget, ``window_search.STEP1_MAX_ITER``; issue #22: infeasible answers at most 2 s
after the screen). The first attempt always runs both its step-1 starts (on the node's
stream at D = 8 s the first attempt's reaching start stalled at 150 iterations where its
coasting start converged in 31); from the second attempt on, the step 1 running when the
budget runs out is stopped, and no start is begun after it. Once a step 1 converges
(evidence that the window holds a capture) the budget no longer applies. Counted in
iterations, not seconds, so that the answer does not depend on the machine's load.

Measured 2026-12-24 (``tools/window_study.py`` searches, 64 made-up boxes and 10 perturbed
paper cases, and the node's stream at 7 phases of the S/C target): every step 1 that
converged did so at its search's first attempt, in 17-90 iterations (0.13-0.91 s; the
streaming demo's window starts took at most 136 from the reaching guess); without the
budget the 9 searches that the solver alone answered infeasible ran 2-4 attempts, each of
whose step-1 starts spent 150 iterations or ended in IPOPT's local infeasibility, 3.3-10.2 s
after the screen. With this budget they answered 1.7-2.0 s after it where IPOPT called the
first attempt's starts locally infeasible and 3.0-3.2 s where both spent their 150
iterations (4 boxes); every solved search kept its start. With the two starts side by side
(``PlannerSettings.step1_workers``; concurrent starts count as the longest of them) and the
unconverged attempts not sampled: 1.83-1.98 s for all 7 of those boxes (medians of 3)."""

ReasonName = str
"""One of: "ok", "out of reach", "grasp speed", "grasp rate", "arm turned away", "early",
"past", and (set by the window search) "arm short", "arm slow"."""


@dataclass(frozen=True)
class StartScreen:
    """One screened start.

    Attributes:
        offset_s: the start, s after the request's state time.
        reason: "ok" (worth solving), or why not: "out of reach" (no admissible contact time
            has the grasp point within R_max), "grasp speed" / "grasp rate" (in reach only
            where the grasp feature moves or turns faster than the grasp frame can),
            "early" (the aim is more than ``max_lead_s`` after the start), "past" (the aim
            is less than tf_min after it: the grasp point is already receding).
        lead_s: time from the start to the aim: in the first run of admissible contact
            times that reaches into the start's t_f bounds, the one at which the grasp point
            is nearest the chaser's centre of mass (deepest inside the reach bound), s (inf
            if none; below tf_min for a "past" start).
        first_contact_s: time from the start to the first admissible contact time, s.
        distance_m: the grasp point's distance from the centre of mass at the aim, m.
        run_end_s: time from the start to the last admissible contact of that run (within
            the start's t_f bounds), s.
    """

    offset_s: float
    reason: ReasonName
    lead_s: float
    first_contact_s: float
    distance_m: float
    run_end_s: float = math.inf
    max_lead_s: float = math.inf
    """The screen's ``max_lead_s`` (the t_f guess of the request), s."""

    @property
    def promising(self) -> bool:
        return self.reason == "ok"

    def tf_guess_s(self, tf_min_s: float, tf_max_s: float) -> float:
        """A first t_f for this start: contact at the aim (``lead_s``), clipped to the
        bounds; for a receding grasp point (the aim before tf_min) half way from tf_min to
        the end of its run in the bounds, at most ``max_lead_s``, s. (For the paper's S/C case the aim is 7.7-8.0 s after the paper's start,
        where the nozzle also points at the chaser within 5 deg; its optimum has t_f 7.2 s.)"""
        if not math.isfinite(self.lead_s):
            return float(tf_min_s)
        if self.lead_s < tf_min_s:  # receding: half way to where it leaves the bounds (a target
            # always in reach, e.g. at rest, has no nearest instant: then the request's guess)
            return float(np.clip(min(0.5 * (tf_min_s + self.run_end_s), self.max_lead_s), tf_min_s, tf_max_s))
        return float(np.clip(self.lead_s, tf_min_s, tf_max_s))


@dataclass(frozen=True)
class WindowScreen:
    """The screened starts of one window search, in start order."""

    starts: tuple[StartScreen, ...]
    reach_m: float
    """R_max, m."""
    grasp_speed_bound_mps: float
    grasp_rate_bound_rad_s: float
    arm_reach_m: float = math.nan
    """The arm's reach from its shoulder, m (``prechecks.arm_reach``)."""

    @property
    def promising(self) -> list[StartScreen]:
        return [s for s in self.starts if s.promising]

    def stretch_starts(self, tf_max_s: float, *, count: int = STRETCH_ATTEMPTS, spacing_s: float = STRETCH_SPACING_S) -> list[StartScreen]:
        """Starts for a *stretched* approach: where the screen ends in a band of "early" starts
        (the grasp point's next pass nearest the chaser lies more than the t_f guess after the
        horizon's last starts), the starts of that band whose aim is at least
        ``STRETCH_TF_MARGIN_S`` inside ``tf_max_s``, latest first (the shortest of the long
        manoeuvres), ``spacing_s`` apart, at most ``count``. Their t_f guess is the lead to the
        aim (``StartScreen.tf_guess_s``).

        Why: the pre-loaded chaser turns, so the capture geometry comes back later than the
        target's revolution (~144 s for the paper's S/C case against 72 s): from about half of
        the phases the next short approach starts beyond a one-revolution horizon. An approach
        that starts within the horizon and spends longer reaching the same pass is a capture
        too. Measured on the streaming demo's S/C truth described 100 s before the paper's
        start (the short approaches start 92.8-104.4 s later): starts at 40.8, 60.0, 74.8 and
        90.0 s solved and verified with t_f 60.0, 42.7, 28.4 and 13.7 s (contact 100.8-103.7 s),
        10.3, 10.7, 6.4 and 4.3 s of planning each."""
        trailing: list[StartScreen] = []
        for start in reversed(self.starts):
            if start.reason != "early":
                break
            trailing.append(start)
        out: list[StartScreen] = []
        for start in trailing:
            if len(out) >= count:
                break
            if start.lead_s > tf_max_s - STRETCH_TF_MARGIN_S + 1e-9:
                continue
            if out and out[-1].offset_s - start.offset_s < spacing_s - 1e-9:
                continue
            out.append(start)
        return out

    def with_reasons(self, reasons: dict[float, ReasonName]) -> WindowScreen:
        """This screen with the starts at the given offsets (s) given new reasons (the
        window search's own verdicts, e.g. "arm short")."""
        starts = tuple(dataclasses.replace(s, reason=reasons[s.offset_s]) if s.offset_s in reasons else s for s in self.starts)
        return dataclasses.replace(self, starts=starts)

    def bands(self) -> list[tuple[str, float, float]]:
        """(reason, first start, last start) of each run of starts with the same reason, s."""
        out: list[tuple[str, float, float]] = []
        for s in self.starts:
            if out and out[-1][0] == s.reason:
                out[-1] = (s.reason, out[-1][1], s.offset_s)
            else:
                out.append((s.reason, s.offset_s, s.offset_s))
        return out

    def describe(self) -> str:
        """The bands in words, e.g. "out of reach for starts 8-64 s; grasp rate 64-70 s"."""
        words = {
            "ok": "worth solving",
            "out of reach": "out of reach",
            "grasp speed": "the grasp point too fast for the joint rate limits",
            "grasp rate": "the target turning too fast for the joint rate limits",
            "arm turned away": "the grasp point out of the arm's reach from its shoulder (the base turned away)",
            "early": "the grasp point nearest the chaser later than the t_f guess after the start (a later start reaches it)",
            "past": "the grasp point receding, out of the bounds' reach within t_f_min + 2 s of the start",
            "arm short": f"the arm short of the grasp point (its reaching guess misses it by more than {REACH_MISS_M * 100:.0f} cm)",
            "arm slow": "the arm too slow for the grasp pose (its joints would travel farther than their rate limits allow by the t_f tried)",
        }
        parts = []
        for reason, a, b in self.bands():
            span = f"{a:.1f} s" if a == b else f"{a:.1f}-{b:.1f} s"
            parts.append(f"{words.get(reason, reason)} for starts {span}")
        return "; ".join(parts)


def reach_check_tfs(start: StartScreen, tf_min_s: float, tf_max_s: float) -> list[float]:
    """The t_f values the reach check tries for ``start``: its t_f guess plus
    ``REACH_CHECK_TF_S``, clipped to the bounds, without repeats, s."""
    guess = start.tf_guess_s(tf_min_s, tf_max_s)
    return list(dict.fromkeys(float(np.clip(guess + d, tf_min_s, tf_max_s)) for d in REACH_CHECK_TF_S))


def continued_guess(
    iterate: tuple[np.ndarray, np.ndarray, np.ndarray], delay_s: float, tf_min_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A stopped attempt's iterate (times t from 0 to t_f, OCP states, torques) as a guess for
    a start ``delay_s`` later aiming at the same contact time: the same path in t_f - delay_s
    (times scaled by (t_f - delay_s) / t_f, states and torques as they are). None where the
    shift is more than ``CONTINUE_MAX_SHIFT`` t_f or leaves less than ``tf_min_s``."""
    t, X, U = iterate
    tf = float(t[-1])
    if not (delay_s >= 0 and tf > 0 and delay_s <= CONTINUE_MAX_SHIFT * tf and tf - delay_s >= tf_min_s):
        return None
    return (np.asarray(t, dtype=float) * ((tf - delay_s) / tf), X, U)


def revolution_s(request: CaptureRequest) -> float:
    """One revolution of the target at its angular rate at the request's state time, s (inf
    for a target at rest)."""
    rate = float(np.linalg.norm(np.asarray(request.target_state.angular_velocity, dtype=float)))
    return 2.0 * math.pi / rate if rate > 0 else math.inf


def window_horizon_s(request: CaptureRequest, window_s: float) -> float:
    """The search horizon for a requested window, s: ``window_s``; no longer than one target
    revolution only where the scene repeats after one, a chaser at rest (measured v0 = 0)
    and a target that does not drift.

    A pre-loaded chaser turns with -L_t (Eq. 12): after one revolution of the target its base
    has turned too, and the capture geometry comes back only when both have. Measured on the
    paper's S/C case (the base turns +2.51 deg/s against the target's -5 deg/s): the scene
    repeats after ~144 s; described 100 or 118 s before the paper's start it solves at that
    start (a 120 s horizon), which a one-revolution (72 s) horizon does not see."""
    still = request.v0 is not None and not np.any(np.asarray(request.v0, dtype=float))
    steady = not np.any(np.asarray(request.target_state.com_velocity, dtype=float))
    return float(min(window_s, revolution_s(request))) if still and steady else float(window_s)


def stretch_bound(tf_max_s: float, stretch_tf_max_s: float | None) -> float:
    """The t_f bound of a stretched approach, s: ``stretch_tf_max_s`` (``plan_window``'s, the
    node's parameter), never below the request's own ``tf_max_s`` (None: that bound)."""
    return float(tf_max_s) if stretch_tf_max_s is None else max(float(tf_max_s), float(stretch_tf_max_s))


def live_horizon_s(request: CaptureRequest, window_s: float) -> float:
    """The search horizon of a live request (the node): ``window_s`` and at most one target
    revolution, s. A stream is answered with a trajectory that starts at most one revolution
    after its estimate; a window further out (the pre-loaded chaser turns, so the scene
    repeats later than one revolution: ``window_horizon_s``) is found by a later estimate once
    it is within one revolution. Seen with the whole 120 s searched: a window the node could not
    plan in time (6-8 s ahead on a loaded machine) was answered with a trajectory starting
    113-119 s after its arrival."""
    return float(min(window_s, revolution_s(request)))


def start_grid_step(request: CaptureRequest) -> float:
    """The spacing of the screened starts: the target turns at most ``START_STEP_DEG``
    between two, and at most ``MAX_START_STEP_S``, s."""
    rate = float(np.linalg.norm(np.asarray(request.target_state.angular_velocity, dtype=float)))
    if rate <= 0:
        return MAX_START_STEP_S
    return float(min(MAX_START_STEP_S, math.radians(START_STEP_DEG) / rate))


def request_at(request: CaptureRequest, offset_s: float, chaser_state: ChaserState, assumed: bool) -> CaptureRequest:
    """``request`` moved to start ``offset_s`` later: the target's state there (relabelled
    t = 0) and the chaser's (``chaser_state``; for the assumed chaser only its configuration,
    the planner derives the same pre-load from it: the arm is at rest and L_t is constant)."""
    if request.state_at_tf:
        raise RequestError("a capture window needs the target's state at the start (state_time: t0), not at contact")
    state = request.target_motion.retimed(offset_s).state if offset_s != 0.0 else request.target_state
    return dataclasses.replace(
        request,
        target_state=state,
        q0=chaser_state.q,
        v0=None if assumed else chaser_state.v,
    )
