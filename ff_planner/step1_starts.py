"""Step 1's multi-start (``ff_planner.planner``): which starts, in which order, and how they
are solved, one after the other or side by side.

A start is a first t_f guess and a state guess (``StateGuessKind``). The starts are the first
t_f from both state guesses (the chaser's own first: coasting for a planar chaser, reaching for
a free flyer, or the caller's), then the chaser's own guess at ``MULTI_START_TF_S``; the
multi-start ends at the first start that converges or that fails otherwise than infeasible
(``Planner.solve``). Up to ``PlannerSettings.step1_workers`` starts are solved at the same
time, each on its own IPOPT instance of the one NLP (``TranscribedNLP.twin``); the answer is
the one the starts give one after the other (``first_in_order``).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Literal

from ff_planner.ocp.nlp import TranscribedNLP
from ff_planner.ocp.stagewise import StagewiseNLP
from ff_planner.settings import NLPKey
from ff_planner.solver_results import StepResult

__all__ = ["StateGuessKind", "MULTI_START_TF_S", "start_list", "SolverInstances", "solve_starts", "first_in_order"]

StateGuessKind = Literal["coasting", "reaching"]
"""Step 1's state guesses (``Planner.coasting_guess``, ``Planner.reaching_guess``)."""
MULTI_START_TF_S = (5.0, 10.0, 40.0)
"""Further t_f guesses of step 1 (clipped to the bounds) when IPOPT reports infeasibility."""
NLP = TranscribedNLP | StagewiseNLP


def start_list(
    first_tf: float, tf_bounds: tuple[float, float], planar: bool, first_guess: StateGuessKind | None, max_starts: int | None
) -> list[tuple[float, StateGuessKind]]:
    """The starts (t_f guess s, state guess) in the order they are tried (the module text),
    the t_f guesses clipped to ``tf_bounds`` and repeated ones dropped, at most ``max_starts``."""
    lo, hi = tf_bounds
    guesses = list(dict.fromkeys(min(max(float(g), lo), hi) for g in (first_tf, *MULTI_START_TF_S)))
    kinds: tuple[StateGuessKind, StateGuessKind] = ("coasting", "reaching") if planar else ("reaching", "coasting")
    if first_guess is not None and first_guess != kinds[0]:
        kinds = (kinds[1], kinds[0])
    starts = [(guesses[0], kinds[0]), (guesses[0], kinds[1])] + [(g, kinds[0]) for g in guesses[1:]]
    return starts[:max_starts]


class SolverInstances:
    """An NLP and its twins, for solves at the same time: the twins are made at first use
    (``TranscribedNLP.twin``, less than 1 ms each) and kept with the NLP's key."""

    def __init__(self) -> None:
        self._twins: dict[NLPKey, list[TranscribedNLP]] = {}

    def of(self, key: NLPKey, nlp: NLP, count: int) -> list[NLP]:
        """``count`` instances of ``nlp`` (the NLP of ``key``), the NLP itself first; one only
        for a stage-wise NLP (it has no twin)."""
        if count <= 1 or not isinstance(nlp, TranscribedNLP):
            return [nlp]
        twins = self._twins.setdefault(key, [])
        while len(twins) < count - 1:
            twins.append(nlp.twin())
        return [nlp, *twins[: count - 1]]

    def twins(self, key: NLPKey) -> int:
        """How many twins of ``key``'s NLP are kept."""
        return len(self._twins.get(key, []))

    def drop(self, key: NLPKey) -> None:
        """Forget ``key``'s twins (its NLP was dropped)."""
        self._twins.pop(key, None)


def solve_starts(
    count: int,
    instances: Sequence[NLP],
    solve: Callable[[int, NLP, threading.Event | None], StepResult],
    ends: Callable[[StepResult], bool],
    announce: Callable[[list[int]], None],
) -> StepResult:
    """Starts 1..``count`` in waves of ``len(instances)``: a wave of one is solved on the
    caller's thread (``solve(n, nlp, None)``); a larger one is ``announce``d, then solved side
    by side (``first_in_order``). Stops after the wave whose answer ``ends`` the multi-start;
    returns that answer (else the last start's)."""
    done, result = 0, None
    while done < count and (result is None or not ends(result)):
        wave = list(range(done + 1, min(done + len(instances), count) + 1))
        if len(wave) == 1:
            result = solve(wave[0], instances[0], None)
        else:
            announce(wave)
            result = first_in_order(wave, instances, solve, ends)
        done = wave[-1]
    assert result is not None, "at least one start"
    return result


def first_in_order(
    wave: list[int],
    instances: Sequence[NLP],
    solve: Callable[[int, NLP, threading.Event], StepResult],
    ends: Callable[[StepResult], bool],
) -> StepResult:
    """Solve the step-1 starts ``wave`` (start numbers, in start order) at the same time, one
    per solver instance, and return what solving them one after the other would: the first
    whose result ``ends`` the multi-start, else the last. A later start that finishes first
    waits for the earlier ones; once an earlier one ends the search, the later ones are
    stopped (their event is set) and dropped. An exception of a start is raised here, on the
    caller's thread, after every start has stopped."""
    events = {n: threading.Event() for n in wave}
    results: dict[int, StepResult | BaseException] = {}

    def work(n: int, nlp: NLP) -> None:
        try:
            results[n] = solve(n, nlp, events[n])
        except BaseException as exc:  # noqa: BLE001 - raised again on the caller's thread
            results[n] = exc

    threads = [
        threading.Thread(target=work, args=(n, nlp), name=f"ff_planner step-1 start {n}", daemon=True)
        for n, nlp in zip(wave, instances, strict=False)
    ]
    for thread in threads:
        thread.start()
    chosen: StepResult | None = None
    try:
        for n, thread in zip(wave, threads, strict=False):
            thread.join()
            result = results[n]
            if isinstance(result, BaseException):
                raise result
            chosen = result
            if ends(result):
                break
    finally:
        for event in events.values():
            event.set()  # the later starts stop at their next iteration (the earlier ones have ended)
        for thread in threads:
            thread.join()
    assert chosen is not None
    return chosen
