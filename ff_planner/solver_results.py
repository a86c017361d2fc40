"""What the two-step solver pipeline (ff_planner.planner) hands back: one step's result
(its NLP key and solution), a trajectory (times in s, OCP states and torques at them, as a
warm start or a guess), a request prepared for the NLPs (initial state, target parameters,
bounds), the outcome of both steps, and the default t_f guess (s)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ff_planner.ocp.bounds import NLPBounds
from ff_planner.ocp.nlp import STOPPED, NLPSolution
from ff_planner.request import CaptureRequest
from ff_planner.settings import NLPKey
from ff_planner.target import TargetMotion

__all__ = ["StepResult", "Trajectory", "PreparedRequest", "SolveOutcome", "default_tf_guess"]


@dataclass(frozen=True)
class StepResult:
    """One solver step: its NLP key, the solution and the NLP's build time."""

    key: NLPKey
    solution: NLPSolution
    build_s: float
    starts: int = 1
    """Solves from different t_f guesses this step took (multi-start)."""
    tf_guesses: tuple[float, ...] = ()

    @property
    def method(self) -> str:
        return self.key.method

    @property
    def nodes(self) -> int:
        return self.key.nodes

    @property
    def objective_name(self) -> str:
        return self.key.objective


@dataclass(frozen=True)
class Trajectory:
    """A state/torque history to start a solve from: times ``t`` (s, from 0, increasing),
    states ``X`` (nx x K, the OCP's x = (s, dphi)) and torques ``U`` (nu x K)."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    converged: bool = False
    """A converged solution's (a plan's), not a stopped solve's iterate: a warm step 2 from it
    starts IPOPT's barrier low (``TranscribedNLP.solve(warm=True)``) where the NLP's barrier is
    monotone."""
    same_start: bool = False
    """With ``converged``: the solution of a request for the same capture start (a newer
    estimate of a published window), so a near neighbour of the new optimum: the barrier starts
    low whatever the NLP's strategy (``TranscribedNLP.solve(near=True)``)."""

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X, U) linearly interpolated at ``times`` (clipped to the span)."""
        tq = np.clip(times, self.t[0], self.t[-1])
        X = np.array([np.interp(tq, self.t, row) for row in self.X])
        U = np.array([np.interp(tq, self.t, row) for row in self.U])
        return X, U


@dataclass(frozen=True)
class PreparedRequest:
    """What ``Planner.prepare`` derives from a request: the target's motion, the initial
    state x0 (arm at rest, base velocity v0 of the pre-load), L_t, the NLP's packed target
    parameters, the weights (k1 in the NLP's units), the bounds and the collision margin."""

    motion: TargetMotion
    x0: np.ndarray
    v0: np.ndarray
    L_t: np.ndarray
    p_target: np.ndarray
    kappa: np.ndarray
    bounds: NLPBounds
    margin: float


@dataclass(frozen=True)
class SolveOutcome:
    """What the solver steps returned, before sampling and verification."""

    request: CaptureRequest
    x0: np.ndarray
    v0: np.ndarray
    p_target: np.ndarray
    L_t: np.ndarray
    target: TargetMotion
    """The target's motion with its state at t = 0 (re-timed if it was given at t_f)."""
    step1: StepResult | None
    """None when a warm start replaced step 1."""
    step2: StepResult | None
    total_s: float
    warm_started: bool = False
    cancelled: bool = False

    @property
    def final(self) -> StepResult:
        final = self.step2 if self.step2 is not None else self.step1
        assert final is not None, "a solve outcome has at least one step"
        return final

    @property
    def steps(self) -> list[StepResult]:
        return [s for s in (self.step1, self.step2) if s is not None]

    @property
    def success(self) -> bool:
        return self.step2 is not None and self.final.solution.success

    @property
    def timed_out(self) -> bool:
        return self.final.solution.status == STOPPED and not self.cancelled


def default_tf_guess(tf_min_s: float, tf_max_s: float) -> float:
    """The cold pipeline's first t_f guess, s: the geometric mean sqrt(t_min t_max) of the
    request's bounds (the middle of the range on a log scale; 7.7 s for [1, 60] s).

    Measured on both paper cases (bounds [1, 60] s): from 7.7 s step 1 took 20 and 44 IPOPT
    iterations and step 2 reached the same optimum (t_f 7.249 s and 5.026 s) as from the
    former fixed guess of 20 s, which took 113 and 127 step-1 iterations: a coasting guess
    far longer than the manoeuvre starts step 1 far from any solution. The guess can also
    pick the local optimum: for a 500 kg box target spinning at +3.5 deg/s the plan from
    7.7 s is a 3.56 s approach (Bolza cost 0.0147), from 20 s a 35.8 s one (0.0192). A
    request can set its own (``CaptureRequest.tf_guess_s``)."""
    lo = max(float(tf_min_s), 1e-3)
    hi = max(float(tf_max_s), lo)
    return float(np.sqrt(lo * hi))
