"""The two-step planning pipeline of Jankovic & Kirchner, section 4.

Step 1: min int tau^T tau on a coarse trapezoidal grid with relaxed tolerances, from a
coasting guess (the chaser spinning as one rigid body with its pre-loaded momentum).
Step 2: the Bolza objective of Eq. 9 on the requested transcription (by default one
Chebyshev-Lobatto segment of N nodes), warm-started from step 1 interpolated onto its nodes.

NLPs are built once per (transcription, nodes, objective) and cached on the Planner; a
request only changes bounds and parameters.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_split, preload_base_velocity
from ff_planner.ocp.nlp import STOPPED, NLPBounds, NLPSolution, TranscribedNLP
from ff_planner.ocp.problem import CaptureProblem, TargetParameters
from ff_planner.target import TargetBody, TargetMotion, TargetState, quat_to_matrix
from ff_planner.transcription import get_transcription

__all__ = ["PlannerSettings", "PlanInput", "StepResult", "PlanOutcome", "Planner"]


@dataclass(frozen=True)
class PlannerSettings:
    """Solver settings (the numbers of the pipeline, not of the problem)."""

    method: str = "chebyshev_lobatto"
    nodes: int = 30
    step1_nodes: int = 20
    step1_tol: float = 1e-4
    step2_tol: float = 1e-6
    step1_max_iter: int = 1500
    step2_max_iter: int = 1500
    verbose: bool = False


@dataclass(frozen=True)
class PlanInput:
    """One planning request, in core types (SI, world frame).

    ``target_state`` is the target's state at t = 0 if ``state_at_tf`` is false, else its
    state at contact (the planner then re-times it to the solution's t_f).
    """

    target_body: TargetBody
    target_state: TargetState
    state_at_tf: bool
    q0: np.ndarray
    """Chaser configuration at t_0 (Pinocchio q)."""
    tf_min_s: float
    tf_max_s: float
    kappa: tuple[float, float, float]
    kinetic_energy_max_j: float | None = None
    collision_margin_m: float = 0.05
    eq6: bool = True
    mayer_omega_unit: str = "deg/s"
    """Unit of |w_b(t_f)| in the Mayer term k1 |w_b(t_f)| of Eq. 9: ``"deg/s"`` or ``"rad/s"``."""
    q_arm_lower: np.ndarray | None = None
    """Joint position limits, rad; None: the URDF's (also for the three below)."""
    q_arm_upper: np.ndarray | None = None
    v_arm_limit: np.ndarray | None = None
    """Joint rate limits, rad/s (symmetric)."""
    tau_limit: np.ndarray | None = None
    """Joint torque limits, N m (symmetric)."""

    def limits(self, chaser: Chaser) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q_lower, q_upper, v_limit, tau_limit) in force for this request."""

        def pick(value: np.ndarray | None, default: np.ndarray) -> np.ndarray:
            return default if value is None else np.asarray(value, dtype=float)

        return (
            pick(self.q_arm_lower, chaser.q_arm_lower),
            pick(self.q_arm_upper, chaser.q_arm_upper),
            pick(self.v_arm_limit, chaser.v_arm_limit),
            pick(self.tau_limit, chaser.tau_arm_limit),
        )


@dataclass(frozen=True)
class StepResult:
    method: str
    nodes: int
    objective_name: str
    solution: NLPSolution
    build_s: float


@dataclass(frozen=True)
class PlanOutcome:
    """What the two solver steps returned (before verification)."""

    request: PlanInput
    x0: np.ndarray
    v0: np.ndarray
    p_target: np.ndarray
    L_t: np.ndarray
    target: TargetMotion
    """The target's motion with its state at t = 0 (re-timed if it was given at t_f)."""
    step1: StepResult
    step2: StepResult | None
    total_s: float

    @property
    def final(self) -> StepResult:
        return self.step2 if self.step2 is not None else self.step1

    @property
    def success(self) -> bool:
        return self.final.solution.success and (self.step2 is not None)

    @property
    def timed_out(self) -> bool:
        return self.final.solution.status == STOPPED


@dataclass
class Planner:
    """Plans capture approaches for one chaser. Thread-safe: one solve at a time."""

    chaser: Chaser
    settings: PlannerSettings = field(default_factory=PlannerSettings)
    progress: Callable[[str], None] | None = None

    def __post_init__(self) -> None:
        self.problem = CaptureProblem(self.chaser)
        self._nlps: dict[tuple[str, int, str], TranscribedNLP] = {}
        self._lock = threading.Lock()
        self._cancelled = False

    def cancel(self) -> None:
        """Stop a running solve at its next iteration, and every later one (shutdown)."""
        self._cancelled = True
        for nlp in list(self._nlps.values()):
            nlp.cancel()

    def _say(self, text: str) -> None:
        if self.progress is not None:
            self.progress(text)

    def nlp(self, method: str, nodes: int, objective: str) -> TranscribedNLP:
        """The cached NLP for (method, nodes, objective), built on first use."""
        key = (method, nodes, objective)
        if key not in self._nlps:
            self._say(f"building the {method} NLP with {nodes} nodes ({objective}) ...")
            tol = self.settings.step1_tol if objective == "min_torque" else self.settings.step2_tol
            max_iter = self.settings.step1_max_iter if objective == "min_torque" else self.settings.step2_max_iter
            self._nlps[key] = TranscribedNLP(
                self.problem, get_transcription(method, nodes), objective, tol=tol, max_iter=max_iter, verbose=self.settings.verbose
            )
            self._say(f"  built in {self._nlps[key].build_s:.1f} s")
        return self._nlps[key]

    # -- request -> numbers -------------------------------------------------------------------
    def _target_parameters(self, inp: PlanInput, L_t: np.ndarray, h0: np.ndarray) -> TargetParameters:
        body, st = inp.target_body, inp.target_state
        w = np.asarray(st.angular_velocity, dtype=float)
        rate = float(np.linalg.norm(w))
        axis = w / rate if rate > 0 else np.array([0.0, 0.0, 1.0])
        if body.shape == "box":
            semi = 0.5 * np.asarray(body.size, dtype=float)
        else:
            r, length = body.size
            semi = np.array([r, 0.5 * length, r])
        return TargetParameters(
            com_ref=np.asarray(st.com_position, dtype=float),
            com_velocity=np.asarray(st.com_velocity, dtype=float),
            R_ref=quat_to_matrix(st.orientation),
            spin_axis=axis,
            spin_rate=rate,
            ref_at_tf=inp.state_at_tf,
            grasp_point_body=np.asarray(body.grasp_point_body, dtype=float),
            approach_axis_body=np.asarray(body.approach_axis_body, dtype=float),
            is_cylinder=body.shape == "cylinder",
            semi_axes=semi,
            L_t=L_t,
            h0=h0,
        )

    def _bounds(self, inp: PlanInput, x0: np.ndarray) -> NLPBounds:
        L = self.problem.layout
        q_lo, q_hi, v_lim, tau_lim = inp.limits(self.chaser)
        lower = np.full(L.nx, -np.inf)
        upper = np.full(L.nx, np.inf)
        lower[L.arm_s], upper[L.arm_s] = q_lo, q_hi
        lower[L.arm_v], upper[L.arm_v] = -v_lim, v_lim
        return NLPBounds(
            x0=x0,
            x_lower=lower,
            x_upper=upper,
            u_limit=tau_lim,
            tf_min=inp.tf_min_s,
            tf_max=inp.tf_max_s,
            kinetic_energy_max=np.inf if inp.kinetic_energy_max_j is None else inp.kinetic_energy_max_j,
            eq6=inp.eq6,
        )

    def coasting_guess(self, x0: np.ndarray, p: np.ndarray, tau_nodes: np.ndarray, tf: float) -> np.ndarray:
        """States at tau_nodes * tf of the chaser coasting with zero torque (RK4)."""
        dyn = self.problem.dynamics

        def f(x: np.ndarray, u: np.ndarray) -> ca.DM:
            return dyn(x, u, p)

        u0 = np.zeros(self.problem.layout.nu)
        times = tau_nodes * tf
        X = np.zeros((len(x0), len(times)))
        x = x0.copy()
        t = 0.0
        X[:, 0] = x
        for k in range(1, len(times)):
            steps = max(1, int(np.ceil((times[k] - t) / 0.1)))
            h = (times[k] - t) / steps
            for _ in range(steps):
                k1 = f(x, u0).full().ravel()
                k2 = f(x + 0.5 * h * k1, u0).full().ravel()
                k3 = f(x + 0.5 * h * k2, u0).full().ravel()
                k4 = f(x + h * k3, u0).full().ravel()
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t = times[k]
            X[:, k] = x
        return X

    # -- the pipeline -------------------------------------------------------------------------
    def solve(
        self, inp: PlanInput, *, tf_guess: float | None = None, time_limit_s: float | None = None
    ) -> PlanOutcome:
        """Both steps for one request. ``time_limit_s`` bounds the two solves together (the
        NLPs are built before the clock starts); past it the outcome has ``timed_out``."""
        with self._lock:
            return self._solve(inp, tf_guess, time_limit_s)

    def _solve(self, inp: PlanInput, tf_guess: float | None, time_limit_s: float | None) -> PlanOutcome:
        s = self.settings
        nlp1 = self.nlp("trapezoidal", s.step1_nodes, "min_torque")
        nlp2 = self.nlp(s.method, s.nodes, "bolza")
        start = time.perf_counter()
        deadline = None if time_limit_s is None else time.monotonic() + time_limit_s
        if self._cancelled:
            deadline = -float("inf")
        L = self.problem.layout
        motion = TargetMotion(inp.target_body, inp.target_state)
        self.problem.check_target_motion(motion.is_steady_rotation)
        L_t = motion.angular_momentum()
        v0 = preload_base_velocity(self.chaser, inp.q0, L_t)
        x0 = np.concatenate([L.s_of_q(inp.q0), v0[self.chaser.nv_base :]])
        split = momentum_split(self.chaser, inp.q0, v0)
        h0 = np.concatenate([split.P, split.L])[L.momentum_rows]
        p_target = self._target_parameters(inp, L_t, h0).pack()
        kappa = np.asarray(inp.kappa, dtype=float)
        if inp.mayer_omega_unit == "deg/s":
            kappa[0] *= 180.0 / np.pi
        bounds = self._bounds(inp, x0)
        tf0 = tf_guess if tf_guess is not None else float(np.clip(20.0, inp.tf_min_s, inp.tf_max_s))

        X1 = self.coasting_guess(x0, p_target, nlp1.transcription.tau, tf0)
        self._say(f"step 1: min torque, trapezoidal, {s.step1_nodes} nodes ...")
        sol1 = nlp1.solve(
            bounds, p_target, kappa, inp.collision_margin_m, X1, np.zeros((L.nu, s.step1_nodes)), tf0, deadline=deadline
        )
        self._say(f"  {sol1.status}: {sol1.iterations} iterations, {sol1.solve_s:.2f} s, t_f = {sol1.tf:.2f} s")
        step1 = StepResult("trapezoidal", s.step1_nodes, "min_torque", sol1, nlp1.build_s)
        step2 = None
        if sol1.success:
            W = nlp1.transcription.interpolation_matrix(nlp2.transcription.tau)
            self._say(f"step 2: Bolza objective, {s.method}, {s.nodes} nodes ...")
            sol2 = nlp2.solve(
                bounds, p_target, kappa, inp.collision_margin_m, sol1.X @ W.T, sol1.U @ W.T, sol1.tf, deadline=deadline
            )
            self._say(f"  {sol2.status}: {sol2.iterations} iterations, {sol2.solve_s:.2f} s, t_f = {sol2.tf:.2f} s")
            step2 = StepResult(s.method, s.nodes, "bolza", sol2, nlp2.build_s)
        final_tf = (step2 or step1).solution.tf
        target0 = motion
        if inp.state_at_tf:
            # the given state is at contact: the target's state at t = 0 is it, rewound by t_f
            shifted = dataclasses.replace(inp.target_state, t=final_tf)
            target0 = TargetMotion(inp.target_body, TargetMotion(inp.target_body, shifted).state_at(0.0))
        return PlanOutcome(
            request=inp,
            x0=x0,
            v0=v0,
            p_target=p_target,
            L_t=L_t,
            target=target0,
            step1=step1,
            step2=step2,
            total_s=time.perf_counter() - start,
        )
