"""What a plan that failed a check is given next, and the bookkeeping of its rounds: denser
samples for a file that does not replay (replay_halvings, down to
MIN_SAMPLE_PERIOD_S), more nodes for a solution that misses between them (x
REFINE_FACTOR up to MAX_REFINED_NODES), the running plan's stop token, and the
statistics of the rounds summed into the verified plan's. Spacings in s."""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable

import numpy as np

from ff_planner.chaser_state import momentum_of
from ff_planner.plan import Plan
from ff_planner.planner import Planner, SolveOutcome
from ff_planner.request import CaptureRequest
from ff_planner.sampling import Samples, sample_count, sample_solution, solution_torque
from ff_planner.transcription import get_transcription
from ff_planner.verify import Remedy, Verification, VerifyTolerances, verify_plan

__all__ = [
    "MIN_SAMPLE_PERIOD_S",
    "MAX_REPLAY_HALVINGS",
    "REPLAY_SAFETY",
    "failed_checks",
    "REFINE_FACTOR",
    "MAX_REFINED_NODES",
    "halved",
    "replay_halvings",
    "StopToken",
    "with_earlier_rounds",
    "sample_and_verify",
]


MIN_SAMPLE_PERIOD_S = 0.001
"""The service halves a plan's sample spacing no further than this (``PlanningService.plan``),
s: from the default 10 ms, the finest is 1.25 ms."""


MAX_REPLAY_HALVINGS = 3
"""At most this many halvings of the sample spacing per densification round (``replay_halvings``)."""


REPLAY_SAFETY = 1.5
"""``replay_halvings`` aims at 1 / this of each failed file-replay check's bound."""


def failed_checks(verification: Verification, remedy: Remedy | None = None) -> set[str]:
    """The names of the failed checks (whose ``Check.remedy`` is ``remedy``, if given): the
    checks say themselves what mends them (more nodes, denser samples, nothing)."""
    return {c.name for c in verification.checks if not c.passed and (remedy is None or c.remedy is remedy)}


REFINE_FACTOR = 1.5


MAX_REFINED_NODES = 60
"""Step 2 is re-solved on up to this many nodes when the solution checks fail."""


def halved(period_s: float, times: int) -> float:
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


class StopToken:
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


def with_earlier_rounds(plan: Plan, earlier: list[Plan]) -> Plan:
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


def sample_and_verify(
    planner: Planner,
    request: CaptureRequest,
    outcome: SolveOutcome,
    tolerances: VerifyTolerances,
    halvings: dict[tuple[str, int, float], int],
    say: Callable[[str], None],
) -> tuple[Samples, Verification]:
    """Sample ``outcome`` and verify it, halving the sample spacing (down to
    ``MIN_SAMPLE_PERIOD_S``) while a file-replay check of a converged solution fails.

    The spacing starts as many halvings below the requested period as the last verified
    plan of the same transcription and requested period needed (``halvings``, updated here): plans of
    one capture need the same (the S/C case 2.5 ms from 10 ms), and each failed round cost
    a live plan 0.2-0.4 s before its answer (measured in the node: 10 ms 0.2 s, 5 ms
    0.4 s, then 2.5 ms verified 0.7 s). It never starts coarser than that, so a file is at
    most as dense as the last one's; halvings stay powers of two of the request."""
    chaser = planner.chaser
    q0 = np.asarray(planner.problem.configuration(outcome.x0, outcome.p_target).full()).ravel()
    tf = outcome.final.solution.tf
    memory = (outcome.final.method, outcome.final.nodes, float(request.sample_period_s))
    period = halved(float(request.sample_period_s), halvings.get(memory, 0))
    begun = time.monotonic()
    rounds = 0
    while True:
        round_begun = time.monotonic()
        rounds += 1
        n = sample_count(tf, period)
        samples = sample_solution(planner.problem, outcome, n)
        verification = verify_plan(
            chaser,
            outcome.target,
            q0,
            outcome.v0,
            samples,
            tolerances,
            request.limits(chaser),
            tau_of_t=solution_torque(outcome),
            momentum0=None if request.v0 is None else momentum_of(chaser, q0, outcome.v0),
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
        replay_fails = failed_checks(verification, Remedy.SAMPLES)
        motion_fails = get_transcription(outcome.final.method, outcome.final.nodes).integrates and bool(failed_checks(verification) - replay_fails)
        if not outcome.success or not replay_fails or motion_fails or period / 2 < MIN_SAMPLE_PERIOD_S:
            if outcome.success and verification.passed:
                halvings[memory] = round(math.log2(request.sample_period_s / period))
            verdict = "verified" if verification.passed else f"not verified ({', '.join(sorted(failed_checks(verification)))})"
            spacing = f"{1000 * tf / (n - 1):.3g} ms"
            say(f"sampled every {spacing} and {verdict} in {time.monotonic() - begun:.2f} s ({rounds} round{'s' if rounds > 1 else ''})")
            return samples, verification
        period = halved(period, replay_halvings(verification, replay_fails))
        while sample_count(tf, period) == n and period / 2 >= MIN_SAMPLE_PERIOD_S:
            period /= 2  # a short plan's MIN_SAMPLES are closer than the period: halve on
        replay = ", ".join(sorted(replay_fails))
        took = time.monotonic() - round_begun
        say(f"the plan file does not replay at this spacing ({replay}; {took:.2f} s): sampling every {1000 * period:.3g} ms")
