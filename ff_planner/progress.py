"""Progress of one plan while it runs: what a caller (the node's action feedback, the CLI)
is told at each solver iteration and at each stage.

Stages, in the order a plan may pass them: ``"prechecks"``, ``"step 1"`` (the coarse
min-torque solve on the trapezoidal grid, possibly from several t_f guesses),
``"step 2"`` (the Bolza solve on the collocation grid; ``"step 2 (warm start)"`` from a
previous plan, and for a refinement on more nodes from the plan that did not verify),
``"verifying"`` (sampling, re-simulation, limits, collisions).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Progress", "ProgressSink", "ProgressClock"]


@dataclass(frozen=True)
class Progress:
    """One report: the stage, the IPOPT iteration within it (0 at a stage's start), the
    objective at that iteration (NaN outside a solve) and the wall time since the plan began, s."""

    stage: str
    iteration: int
    objective: float
    elapsed_s: float


ProgressSink = Callable[[Progress], None]
"""Told every report; it runs on the planning thread, inside IPOPT's iteration callback, so
it should be quick (a sink that raises is dropped for the rest of the solve)."""


class ProgressClock:
    """Numbers the iterations of each stage and stamps the reports with the time since the
    plan began; a no-op when there is no sink."""

    def __init__(self, sink: ProgressSink | None) -> None:
        self._sink = sink
        self._t0 = time.monotonic()
        self._stage = ""
        self._iteration = 0

    def stage(self, name: str) -> None:
        """A stage begins (reported with iteration 0, objective NaN)."""
        self._stage, self._iteration = name, 0
        self._tell(float("nan"))

    def iteration(self, objective: float) -> None:
        """One solver iteration of the current stage."""
        self._iteration += 1
        self._tell(objective)

    def _tell(self, objective: float) -> None:
        if self._sink is not None:
            self._sink(Progress(self._stage, self._iteration, objective, time.monotonic() - self._t0))
