"""Step-1 starts solved at the same time (``PlannerSettings.step1_workers``): the answer is
the one the starts give one after the other, whatever finishes first.

The ordering rule is tested on made-up solves (``first_in_order``: no NLP); the planner's
answer with two workers is compared with one worker's, iterate for iterate, on the paper's
S/C case, where a bounded first start fails and the second converges, and where the first
converges.
"""

from __future__ import annotations

import dataclasses as dc
import math
import threading

import numpy as np
import pytest

from ff_planner.errors import UsageError
from ff_planner.ocp.nlp import NLPSolution
from ff_planner.planner import STEP1_BUDGET, StepResult
from ff_planner.progress import Progress, ProgressClock
from ff_planner.settings import MAX_STEP1_WORKERS, PlannerSettings
from ff_planner.status import IPOPT_INFEASIBLE
from ff_planner.step1_starts import first_in_order, start_list
from ff_planner.window_search import _VerdictBudget

INFEASIBLE = sorted(IPOPT_INFEASIBLE)[0]


def _result(n: int, status: str) -> StepResult:
    sol = NLPSolution(np.zeros((1, 1)), np.zeros((1, 1)), 1.0, status == "Solve_Succeeded", status, n, 0.0, 0.0, 0.0)
    return StepResult(PlannerSettings().step1_key, sol, 0.0, starts=n)


def _ends(r: StepResult) -> bool:
    return r.solution.success or r.solution.status not in IPOPT_INFEASIBLE | {STEP1_BUDGET}


class _Script:
    """Made-up starts: start n waits for the starts in ``after[n]`` to finish (or for its own
    stop); a start in ``hold`` runs until it is stopped; then it records that it finished
    and returns ``status[n]`` (or raises it)."""

    def __init__(self, status: dict[int, str | Exception], after: dict[int, list[int]] | None = None, hold: frozenset[int] = frozenset()) -> None:
        self.status, self.after, self.hold = status, after or {}, hold
        self.finished: list[int] = []
        self.stopped: set[int] = set()
        self.done = {n: threading.Event() for n in status}

    def solve(self, n: int, _nlp: object, stop: threading.Event) -> StepResult:
        try:
            for m in self.after.get(n, []):
                while not self.done[m].wait(0.01):
                    if stop.is_set():
                        self.stopped.add(n)
                        return _result(n, "User_Requested_Stop")
            if n in self.hold:
                if not stop.wait(60.0):
                    raise AssertionError(f"start {n} was never stopped")
                self.stopped.add(n)
                return _result(n, "User_Requested_Stop")
            outcome = self.status[n]
            if isinstance(outcome, Exception):
                raise outcome
            return _result(n, outcome)
        finally:
            self.finished.append(n)
            self.done[n].set()


def test_the_first_start_that_converges_wins_and_the_later_one_is_stopped() -> None:
    script = _Script({1: "Solve_Succeeded", 2: "Solve_Succeeded"}, hold=frozenset({2}))
    chosen = first_in_order([1, 2], [None, None], script.solve, _ends)  # type: ignore[list-item]
    assert chosen.starts == 1 and script.stopped == {2}


def test_a_later_start_that_converges_first_waits_for_the_earlier_ones() -> None:
    """Start 2 converges before start 1 has ended; start 1 then converges too: start 1's
    answer, as one after the other would give. Then start 1 fails: start 2's."""
    script = _Script({1: "Solve_Succeeded", 2: "Solve_Succeeded"}, {1: [2]})
    chosen = first_in_order([1, 2], [None, None], script.solve, _ends)  # type: ignore[list-item]
    assert script.finished == [2, 1] and chosen.starts == 1
    script = _Script({1: INFEASIBLE, 2: "Solve_Succeeded"}, {1: [2]})
    chosen = first_in_order([1, 2], [None, None], script.solve, _ends)  # type: ignore[list-item]
    assert script.finished == [2, 1] and chosen.starts == 2 and not script.stopped


def test_every_start_fails_the_last_one_is_the_answer() -> None:
    script = _Script({1: INFEASIBLE, 2: STEP1_BUDGET, 3: INFEASIBLE})
    chosen = first_in_order([1, 2, 3], [None] * 3, script.solve, _ends)  # type: ignore[list-item]
    assert chosen.starts == 3 and chosen.solution.status == INFEASIBLE and sorted(script.finished) == [1, 2, 3]


def test_an_error_of_a_start_is_raised_on_the_callers_thread_unless_an_earlier_one_ended() -> None:
    script = _Script({1: INFEASIBLE, 2: RuntimeError("start 2 broke")})
    with pytest.raises(RuntimeError, match="start 2 broke"):
        first_in_order([1, 2], [None, None], script.solve, _ends)  # type: ignore[list-item]
    script = _Script({1: "Solve_Succeeded", 2: RuntimeError("start 2 broke")}, {2: [1]})
    assert first_in_order([1, 2], [None, None], script.solve, _ends).starts == 1  # type: ignore[list-item]


def test_concurrent_starts_report_one_stage_with_their_own_counts_and_cost_the_longest() -> None:
    """ProgressClock numbers each start's iterations; the verdict budget charges concurrent
    starts what the longest has run (the time the search spent), serial ones their sum."""
    heard: list[Progress] = []
    budget = _VerdictBudget(10, heard.append)
    clock = ProgressClock(budget.sink)
    clock.stage("step 1", 1)
    for _ in range(4):
        clock.iteration(1.0, 1)
        clock.iteration(1.0, 2)
    clock.iteration(1.0, 2)
    assert [(p.start, p.iteration) for p in heard[-3:]] == [(1, 4), (2, 4), (2, 5)]
    assert budget.used == 5  # not 9
    clock.stage("step 1", 3)  # the next start, alone
    for _ in range(3):
        clock.iteration(1.0, 3)
    assert budget.used == 8
    budget.armed = True
    assert not budget.spent()
    clock.iteration(1.0, 3)
    clock.iteration(1.0, 3)
    assert budget.used == 10 and budget.spent()


def test_the_starts_are_the_first_tf_from_both_guesses_then_the_chasers_own_at_the_others() -> None:
    """``start_list``: the chaser's own guess first (coasting for a planar chaser, reaching for
    a free flyer, or the caller's), the t_f guesses clipped to the bounds, repeats dropped."""
    planar = [(7.0, "coasting"), (7.0, "reaching"), (5.0, "coasting"), (10.0, "coasting"), (40.0, "coasting")]
    assert start_list(7.0, (1.0, 60.0), True, None, None) == planar
    assert start_list(7.0, (1.0, 60.0), False, None, 3) == [(7.0, "reaching"), (7.0, "coasting"), (5.0, "reaching")]
    assert start_list(7.0, (1.0, 60.0), True, "reaching", 2) == [(7.0, "reaching"), (7.0, "coasting")]
    assert start_list(12.0, (8.0, 12.0), True, None, None) == [(12.0, "coasting"), (12.0, "reaching"), (8.0, "coasting"), (10.0, "coasting")]


@pytest.mark.parametrize("bad", [0, MAX_STEP1_WORKERS + 1, True, 1.5, "2"])
def test_settings_refuse_a_bad_worker_count(bad) -> None:
    with pytest.raises(UsageError, match="step1_workers"):
        PlannerSettings(step1_workers=bad)


def _solve_with(planner, workers: int, request, **kw):
    before = planner.settings
    planner.settings = dc.replace(before, step1_workers=workers)
    try:
        return planner.solve(request, **kw)
    finally:
        planner.settings = before


def _same_step(a: StepResult | None, b: StepResult | None) -> None:
    assert a is not None and b is not None
    assert (a.solution.status, a.solution.iterations, a.starts, a.tf_guesses) == (b.solution.status, b.solution.iterations, b.starts, b.tf_guesses)
    np.testing.assert_array_equal(a.solution.X, b.solution.X)
    np.testing.assert_array_equal(a.solution.U, b.solution.U)
    assert a.solution.tf == b.solution.tf


@pytest.mark.parametrize("chosen", [1, 2], ids=["the first start converges", "the first start runs out of iterations, the second converges"])
def test_two_workers_give_what_one_after_the_other_gives(planner, base_input, chosen) -> None:
    """The paper's S/C case, step 1 from the reaching guess first, then the coasting one
    (measured: 17 and 12 iterations alone). For the second case each start gets an
    iteration budget between the two counts: the first stops at it, the second converges.
    Two workers: the same starts, iterates and t_f as one, bit for bit, step 2 included."""
    alone = {g: planner.solve(base_input, max_starts=1, step1_first_guess=g).step1.solution for g in ("reaching", "coasting")}
    assert all(s.success for s in alone.values())
    n_reaching, n_coasting = alone["reaching"].iterations, alone["coasting"].iterations
    assert n_coasting + 1 < n_reaching, f"the case no longer separates the starts: {n_reaching} and {n_coasting} iterations"
    budget = None if chosen == 1 else (n_reaching + n_coasting) // 2
    kw = {"max_starts": 2, "step1_max_iter": budget, "step1_first_guess": "reaching"}
    one = _solve_with(planner, 1, base_input, **kw)
    two = _solve_with(planner, 2, base_input, **kw)
    assert one.step1 is not None and one.step1.starts == chosen and one.step1.solution.success
    _same_step(one.step1, two.step1)
    _same_step(one.step2, two.step2)
    assert math.isfinite(two.step2.solution.objective)  # type: ignore[union-attr]
    assert planner.instances.twins(planner.settings.step1_key) == 1  # one twin, kept for the next solve
