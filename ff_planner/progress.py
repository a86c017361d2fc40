"""Progress of one plan while it runs: what a caller (the node's action feedback, the CLI)
is told at each solver iteration and at each stage.

Stages, in the order a plan may pass them: ``"prechecks"``, ``"step 1"`` (the coarse
min-torque solve on the trapezoidal grid, possibly from several t_f guesses),
``"step 2"`` (the Bolza solve on the collocation grid; ``"step 2 (warm start)"`` from a
previous plan, and for a refinement on more nodes from the plan that did not verify),
``"verifying"`` (sampling, re-simulation, limits, collisions).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Progress", "ProgressSink", "ProgressClock"]


@dataclass(frozen=True)
class Progress:
    """One report: the stage, the IPOPT iteration within it (0 at a stage's start), the
    objective at that iteration (NaN outside a solve) and the wall time since the plan began,
    s. ``start``: in step 1, the start (1, 2, ... in start order) the iteration is of; the
    starts that run at the same time (``PlannerSettings.step1_workers``) share one stage,
    each with its own iteration count. 0 elsewhere."""

    stage: str
    iteration: int
    objective: float
    elapsed_s: float
    start: int = 0


ProgressSink = Callable[[Progress], None]
"""Told every report; it runs on the planning thread, inside IPOPT's iteration callback, so
it should be quick (a sink that raises is dropped for the rest of the solve)."""


class ProgressClock:
    """Numbers the iterations of each stage and stamps the reports with the time since the
    plan began; a no-op when there is no sink. Thread-safe: the step-1 starts that run at
    the same time (``PlannerSettings.step1_workers``) report into one stage, their
    iterations numbered together, and the sink is called by one thread at a time."""

    def __init__(self, sink: ProgressSink | None) -> None:
        self._sink = sink
        self._t0 = time.monotonic()
        self._stage = ""
        self._iterations: dict[int, int] = {}
        self._lock = threading.RLock()  # a sink may report again from within

    def stage(self, name: str, start: int = 0) -> None:
        """A stage begins (reported with iteration 0, objective NaN); ``start``: see ``Progress``."""
        with self._lock:
            self._stage, self._iterations = name, {}
            self._tell(start, 0, float("nan"))

    def iteration(self, objective: float, start: int = 0) -> None:
        """One solver iteration of the current stage (of step-1 start ``start``)."""
        with self._lock:
            n = self._iterations[start] = self._iterations.get(start, 0) + 1
            self._tell(start, n, objective)

    def _tell(self, start: int, iteration: int, objective: float) -> None:
        if self._sink is not None:
            self._sink(Progress(self._stage, iteration, objective, time.monotonic() - self._t0, start))
