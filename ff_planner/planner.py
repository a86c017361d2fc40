"""The two-step solver pipeline of Jankovic & Kirchner, section 4.

Step 1: min int tau^T tau on a coarse trapezoidal grid with relaxed tolerances, over a first
t_f guess, the geometric mean of the t_f bounds (``default_tf_guess``), from a state guess
(``ff_planner.ocp.first_guess``): for a free-flyer chaser the reaching guess (the arm moving
smoothly to a configuration at the grasp feature at t_f, the base following from the
conserved momentum), for the planar chaser the coasting one (measured: the reaching guess
made step 1 infeasible for some phases of the paper's S/C target in the ROS tests, where
coasting solves). If IPOPT reports step 1 infeasible, the other state guess is tried at the
same t_f, then the chaser's own at other t_f guesses, two starts at a time (``step1_starts``).
Step 2: the Bolza objective of Eq. 9 on the requested transcription (by default one
Chebyshev-Lobatto segment of N nodes), warm-started from step 1 interpolated onto its nodes.
A warm start (a previous solution's states and torques over time) replaces step 1; from a plan
for the same start IPOPT's barrier starts low first; if step 2 fails from it, the cold pipeline
runs. NLPs are built once per ``NLPKey`` (``ff_planner.settings``) and cached on the Planner; a
request only changes bounds and parameters. Users go through ``ff_planner.service``.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from ff_planner.chaser_state import ChaserState
from ff_planner.errors import RequestError
from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_split, momentum_to_balance, preload_base_velocity
from ff_planner.ocp.bounds import NLPBounds
from ff_planner.ocp.first_guess import coasting_states, reaching_states
from ff_planner.ocp.nlp import STOPPED, TranscribedNLP
from ff_planner.ocp.nlp_cache import NLPCache, cache_enabled, nlp_fingerprint
from ff_planner.ocp.node_code import code_dir, node_recipe
from ff_planner.ocp.problem import CaptureProblem, TargetParameters
from ff_planner.ocp.stagewise import StagewiseNLP
from ff_planner.paths import c_compiler
from ff_planner.progress import ProgressClock
from ff_planner.request import CaptureRequest
from ff_planner.settings import NLPKey, PlannerSettings
from ff_planner.solver_results import PreparedRequest, SolveOutcome, StepResult, Trajectory, default_tf_guess
from ff_planner.status import IPOPT_INFEASIBLE
from ff_planner.step1_starts import SolverInstances, StateGuessKind, solve_starts, start_list
from ff_planner.target import TargetMotion
from ff_planner.transcription import get_transcription
from ff_planner.transcription.rk4_shooting import SUBSTEPS as SHOOTING_SUBSTEPS

__all__ = ["StepResult", "SolveOutcome", "Trajectory", "Planner", "default_tf_guess", "STEP1_BUDGET", "StateGuessKind"]

LIMIT_BACKOFF = 0.005
"""The NLP imposes joint position, rate and torque limits this fraction inside the true ones."""
STEP1_BUDGET = "Step1_Budget_Exhausted"
"""The status of a step-1 start stopped by its iteration budget (``Planner.solve``)."""
REACH_CHECK_NODES = 41
"""Nodes of the reaching guess in ``Planner.reach_miss`` (only its end is used)."""
SHOOTING_MAX_ITER = 80
"""Full SQP steps of the shooting method's step 2 before the paper's method takes over from the
same step-1 solution (``PlannerSettings.fallback_key``): 16-38 converged on the paper cases, 66
on the S/C case's newer estimate, which the line-search SQP did not solve in 300."""
WARM_SHOOTING_MAX_ITER = 25
"""Full SQP steps a shooting warm start gets before the cold pipeline runs instead."""
WARM_MAX_ITER = 60
"""IPOPT iterations a collocation warm start gets before the cold pipeline runs instead (17-38
converged on the paper cases' newer estimates, cold 47-48; a stretched 55 s approach planned
again from its own plan ran 475 towards the t_f bound where cold took 46 + 86)."""
NEAR_MAX_ITER = 30
"""IPOPT iterations of a same-start warm start from the low barrier (``Trajectory.same_start``:
15-19 converged on the paper cases, spin x1.003-1.02) before the usual warm start is tried."""
WARM_BUDGET = "Warm_Start_Budget_Exhausted"
"""The status of a warm start stopped by its iteration budget."""


class Planner:
    """Plans capture approaches for one chaser. Thread-safe: one solve at a time."""

    def __init__(
        self,
        chaser: Chaser,
        settings: PlannerSettings | None = None,
        progress: Callable[[str], None] | None = None,
        *,
        nlp_cache: NLPCache | bool = True,
    ) -> None:
        """``nlp_cache``: where built NLPs are kept on disk (``ff_planner.ocp.nlp_cache``);
        True: the default folder, unless ``$FF_PLANNER_NLP_CACHE`` is ``0``/``off``/``no``;
        False: build every NLP."""
        self.chaser = chaser
        self.settings = settings or PlannerSettings()
        self.progress = progress
        if nlp_cache is True:
            self.nlp_cache: NLPCache | None = NLPCache(progress=progress) if cache_enabled() else None
        else:
            self.nlp_cache = nlp_cache or None
        self.problem = CaptureProblem(chaser)
        self._nlps: dict[NLPKey, TranscribedNLP | StagewiseNLP] = {}
        self.instances = SolverInstances()
        """The step-1 NLP's twins, for its starts side by side (``ff_planner.step1_starts``)."""
        self._lock = threading.Lock()

    def _say(self, text: str) -> None:
        if self.progress is not None:
            self.progress(text)

    # -- NLP cache ----------------------------------------------------------------------------
    @property
    def built(self) -> tuple[NLPKey, ...]:
        """Keys of the NLPs built so far."""
        return tuple(self._nlps)

    def nlp(self, key: NLPKey) -> TranscribedNLP | StagewiseNLP:
        """The cached NLP for ``key``, built on first use."""
        if key not in self._nlps and key.method == "shooting":
            self._nlps[key] = self._shooting_nlp(key)
        if key not in self._nlps:
            self._say(f"building the {key.method} NLP with {key.nodes} nodes ({key.objective}) ...")
            # compiled node functions are a cache too; an NLP assembled from them is not stored
            compile_dir = code_dir(self.nlp_cache is not None)
            cache = self.nlp_cache if compile_dir is None else None
            fingerprint = nlp_fingerprint(self.chaser.fingerprint(), key._asdict()) if cache else None
            recipe = node_recipe(self.chaser.fingerprint(), key.objective, key.clearance_hessian, key.clearance_rows) if compile_dir else None
            self._nlps[key] = nlp = TranscribedNLP(
                self.problem,
                get_transcription(key.method, key.nodes),
                key.objective,
                tol=key.tol, max_iter=key.max_iter, verbose=key.verbose, smoothing=key.smoothing,
                clearance_hessian=key.clearance_hessian, clearance_rows=key.clearance_rows, deferred_rows=key.deferred_rows,
                mu_strategy=key.mu_strategy, cache=cache, fingerprint=fingerprint, compile_dir=compile_dir, on_build=self._say, node_recipe=recipe,
            )  # fmt: skip
            self._say(nlp.describe())
        return self._nlps[key]

    def _shooting_nlp(self, key: NLPKey) -> StagewiseNLP:
        """The shooting method's NLP: stage-wise, SQP with HPIPM, the RK4 stage compiled when
        a C compiler is there (else CasADi's virtual machine, about 5x slower per Jacobian)."""
        if key.objective != "bolza":
            raise RequestError(f"the shooting method is a step-2 method (Bolza objective), got {key.objective!r}")
        self._say(f"building the stage-wise shooting NLP with {key.nodes - 1} intervals x {SHOOTING_SUBSTEPS} RK4 steps ({key.objective}) ...")
        compiled = c_compiler() is not None
        if not compiled:
            self._say("  no C compiler (gcc or $CC): the RK4 stage runs in CasADi's virtual machine")
        nlp = StagewiseNLP(
            self.problem, "bolza", intervals=key.nodes - 1, substeps=SHOOTING_SUBSTEPS, solver="sqp_hpipm", compiled=compiled,
            clearance_rows=key.clearance_rows, tol=key.tol, max_iter=min(key.max_iter, SHOOTING_MAX_ITER), verbose=key.verbose,
            fallback="none", on_build=self._say,
        )  # fmt: skip
        self._say(f"  built in {nlp.build_s:.1f} s")
        return nlp

    def drop_unused(self, also: tuple[NLPKey, ...] = ()) -> list[NLPKey]:
        """Forget NLPs the current settings do not use (``also``: keep these too); returns
        their keys."""
        keep = set(self.settings.keys) | set(also)
        dropped = [k for k in self._nlps if k not in keep]
        for k in dropped:
            del self._nlps[k]
            self.instances.drop(k)
        return dropped

    # -- request -> numbers -------------------------------------------------------------------
    def _bounds(self, request: CaptureRequest, x0: np.ndarray) -> NLPBounds:
        layout = self.problem.layout
        limits = request.limits(self.chaser)
        # backed off so that the interpolant, which can overshoot between the points where the
        # bounds are imposed, keeps every sample within the true limits (verified to 1e-6)
        span = np.maximum(np.abs(limits.q_lower), np.abs(limits.q_upper)) * LIMIT_BACKOFF
        keep = 1.0 - LIMIT_BACKOFF
        lower = np.full(layout.nx, -np.inf)
        upper = np.full(layout.nx, np.inf)
        lower[layout.arm_s], upper[layout.arm_s] = limits.q_lower + span, limits.q_upper - span
        lower[layout.arm_v], upper[layout.arm_v] = -keep * limits.v_limit, keep * limits.v_limit
        # a start on or a hair past the backed-off bounds (a tracking re-plan joining a stretch
        # where the executing plan runs at its rate limit: measured 0.99500011 of the limit
        # against 0.995) must not make the NLP infeasible: the bounds widen to the start, which
        # is itself within the true limits (verify checks them on every sample)
        lower = np.minimum(lower, x0)
        upper = np.maximum(upper, x0)
        return NLPBounds(
            x0=x0,
            x_lower=lower,
            x_upper=upper,
            u_limit=keep * limits.tau_limit,
            tf_min=request.tf_min_s,
            tf_max=request.tf_max_s,
            kinetic_energy_max=np.inf if request.kinetic_energy_max_j is None else request.kinetic_energy_max_j,
            eq6=request.eq6,
            full_grasp=request.target_body.grasp_match == "full" and self.problem.has_full_grasp,
        )

    def coasting_guess(self, x0: np.ndarray, p: np.ndarray, tau_nodes: np.ndarray, tf: float) -> np.ndarray:
        """States at tau_nodes * tf of the chaser coasting with zero torque
        (``ff_planner.ocp.first_guess.coasting_states``)."""
        return coasting_states(self.problem, x0, p, tau_nodes * tf)

    def reaching_guess(self, x0: np.ndarray, p: np.ndarray, tau_nodes: np.ndarray, tf: float) -> np.ndarray:
        """States at tau_nodes * tf of the chaser whose arm moves smoothly to the grasp
        feature at tf (``ff_planner.ocp.first_guess.reaching_states``): step 1's start for a
        free-flyer chaser, the planar chaser's fallback.

        Measured against the coasting guess (20 step-1 nodes, default t_f guess 7.7 s):
        vega_nutating_3d 29 step-1 iterations instead of 267; the Vega body of that scenario
        spinning flat (a file made for the measurement) solved from 7.7 s where coasting was
        infeasible from 7.7, 5 and 10 s. For the planar chaser it made step 1 infeasible for
        some phases of the paper's S/C target where coasting solves."""
        return reaching_states(self.problem, x0, p, tau_nodes * tf)

    def reach_miss(self, request: CaptureRequest, tf_values: Sequence[float]) -> tuple[float, float]:
        """How far the reaching guess (``reaching_guess``, the base's reaction to the arm
        included) leaves the grasp frame from the grasp point at its t_f: the smallest
        |p_tool(t_f) - g(t_f)| over ``tf_values`` (m; the position rows of the grasp
        equality, x-y for the planar chaser), and that t_f (s).

        A screening heuristic for the window search (``ff_planner.window.REACH_MISS_M``):
        damped least squares is a local method, so a large miss says the arm cannot put its
        tool there from its start without a detour, not that no capture exists."""
        best = (math.inf, math.nan)
        for tf, miss, _rate in self.reach_needs(request, tf_values):
            if miss < best[0]:
                best = (miss, tf)
        return best

    def reach_needs(self, request: CaptureRequest, tf_values: Sequence[float]) -> list[tuple[float, float, float]]:
        """For each t_f in ``tf_values``, what the reaching guess (``reaching_guess``) needs
        to put the grasp frame on the grasp point at t_f: (t_f [s], miss [m], rate ratio).

        miss: |p_tool(t_f) - g(t_f)| of its end configuration (the position rows of the grasp
        equality, x-y for the planar chaser); rate ratio: max_i |phi_i(t_f) - phi_i(0)| /
        (v_max,i t_f), the joint travel to that configuration over what the joint's rate
        limit (the request's, else the URDF's) covers in t_f. Above 1 the arm cannot make
        that travel in t_f even at its limit throughout (with the start's own rates and the
        limit on torque it needs longer still), so no capture through that configuration at
        t_f exists. A screening heuristic: damped least squares picks one configuration near
        the start's; the arm's redundancy may hold another."""
        layout = self.problem.layout
        rows = 2 if layout.planar else 3
        nb, n_arm = layout.n_base_s, layout.nu
        tau = np.linspace(0.0, 1.0, REACH_CHECK_NODES)
        v_max = np.asarray(request.limits(self.chaser).v_limit, dtype=float)
        out: list[tuple[float, float, float]] = []
        with self._lock:
            prep = self.prepare(request)
            phi0 = prep.x0[nb : nb + n_arm]
            for tf in tf_values:
                # one RK4 step per interval: the same mapped function for every t_f (with
                # 0.1 s steps each t_f built its own, 0.7 MB each: the node's memory grew)
                X = reaching_states(self.problem, prep.x0, prep.p_target, tau * float(tf), max_step_s=math.inf)
                eq = np.asarray(self.problem.grasp_equality(X[:, -1], float(tf), prep.p_target).full()).ravel()
                travel = np.abs(X[nb : nb + n_arm, -1] - phi0)
                rate = float(np.max(travel / (v_max * float(tf)))) if float(tf) > 0 else math.inf
                out.append((float(tf), float(np.linalg.norm(eq[:rows])), rate))
        return out

    # -- the pipeline -------------------------------------------------------------------------
    def prepare(self, request: CaptureRequest) -> PreparedRequest:
        """The numbers every solve of ``request`` starts from (no NLP is built or solved): the initial
        state (the request's, else the assumed chaser with the Eq. 12 pre-load), the packed target
        parameters (with the momentum the chaser conserves), weights, bounds. Raises RequestError."""
        layout = self.problem.layout
        motion = request.target_motion
        frame_problem = request.target_body.grasp_frame_problem()
        if frame_problem is not None:
            raise RequestError(f"target: {frame_problem}")
        if request.tf_guess_s is not None and not (math.isfinite(request.tf_guess_s) and request.tf_guess_s > 0):
            raise RequestError(f"tf_guess_s must be a finite number > 0 (s), got {request.tf_guess_s}")
        if request.q0.shape != (self.chaser.model.nq,):
            raise RequestError(f"q0 must have {self.chaser.model.nq} entries, got shape {request.q0.shape}")
        L_t = momentum_to_balance(self.chaser, request.q0, motion)  # about the stack's centre of mass
        if request.v0 is None:
            v0 = preload_base_velocity(self.chaser, request.q0, L_t)
        else:
            v0 = ChaserState.checked(self.chaser, 0.0, request.q0, request.v0, "the request's chaser state").v
        base_reference = layout.reference_of(request.q0)
        x0 = np.concatenate([layout.s_of_q(request.q0, base_reference), v0[self.chaser.nv_base :]])
        split = momentum_split(self.chaser, request.q0, v0)
        h0 = np.concatenate([split.P, split.L])[layout.momentum_rows]
        params = TargetParameters.of(motion, ref_at_tf=request.state_at_tf, h0=h0, window_s=request.tf_max_s, base_reference=base_reference)
        p_target = dataclasses.replace(params, L_t=L_t).pack()  # Eq. 6 against the same L_t
        kappa = np.asarray(request.kappa, dtype=float)
        if request.mayer_omega_unit == "deg/s":
            kappa[0] *= 180.0 / np.pi
        return PreparedRequest(motion, x0, v0, L_t, p_target, kappa, self._bounds(request, x0), request.collision_margin_m)

    def solve(
        self,
        request: CaptureRequest,
        *,
        tf_guess: float | None = None,
        time_limit_s: float | None = None,
        warm_start: Trajectory | None = None,
        should_stop: Callable[[], bool] | None = None,
        step2_nodes: int | None = None,
        progress: ProgressClock | None = None,
        max_starts: int | None = None,
        step1_max_iter: int | None = None,
        step1_first_guess: StateGuessKind | None = None,
        stretched: bool = False,
    ) -> SolveOutcome:
        """The solver steps for one request.

        Args:
            tf_guess: initial t_f of the cold pipeline, s (default: the request's
                ``tf_guess_s``, else ``default_tf_guess``, the geometric mean of its t_f
                bounds; clipped to the bounds).
            time_limit_s: bounds the solves together (the NLPs are built before the clock
                starts); past it the outcome has ``timed_out``.
            warm_start: a previous solution to start step 2 from (step 1 is skipped).
            should_stop: asked at every iteration; true stops the solve (``cancelled``).
            step2_nodes: step 2 on this many nodes instead of the settings' (its NLP is built
                once and kept): the service's refinement of a plan that does not re-simulate.
            progress: told each step's start and each of its iterations (``ff_planner.progress``).
            max_starts: at most this many step-1 starts when IPOPT reports infeasibility
                (default: all of the module text's; a window search, which tries other
                starts of the manoeuvre instead, bounds it).
            step1_max_iter: each step-1 start is stopped after this many IPOPT iterations
                (its status then ``STEP1_BUDGET``, and the next start is tried): an
                infeasible start is answered in bounded time (IPOPT's proof of
                infeasibility took 190-700 iterations, 2-20 s, per start on the paper's S/C
                target at far phases; starts that solve took 20-60). Counted in iterations,
                not seconds: a loaded machine must not change the answer.
            step1_first_guess: the state guess of step 1's first start, "coasting" or
                "reaching" (default: the chaser's own, the module text); the other one is
                the second start.
            stretched: step 2 as a stretched approach's (``PlannerSettings.step2_key_for``:
                ``STRETCH_CLEARANCE_ROWS``, the between-node bounds deferred; its NLP is built
                once and kept).
        """
        if step1_first_guess not in (None, "coasting", "reaching"):
            raise RequestError(f"step1_first_guess must be 'coasting' or 'reaching', got {step1_first_guess!r}")
        if max_starts is not None and max_starts < 1:
            raise RequestError(f"max_starts must be >= 1, got {max_starts}")
        with self._lock:
            return self._solve(
                request,
                tf_guess,
                time_limit_s,
                warm_start,
                should_stop,
                step2_nodes,
                progress or ProgressClock(None),
                max_starts,
                step1_max_iter,
                step1_first_guess,
                stretched,
            )

    def _solve(
        self,
        request: CaptureRequest,
        tf_guess: float | None,
        time_limit_s: float | None,
        warm_start: Trajectory | None,
        should_stop: Callable[[], bool] | None,
        step2_nodes: int | None,
        progress: ProgressClock,
        max_starts: int | None = None,
        step1_max_iter: int | None = None,
        step1_first_guess: StateGuessKind | None = None,
        stretched: bool = False,
    ) -> SolveOutcome:
        settings = self.settings
        key2 = settings.step2_key_for(step2_nodes, stretched=stretched)
        nlp1 = self.nlp(settings.step1_key)
        nlp2 = self.nlp(key2)
        start = time.perf_counter()
        deadline = None if time_limit_s is None else time.monotonic() + time_limit_s
        cancelled = should_stop or (lambda: False)

        def stop() -> bool:
            return cancelled() or (deadline is not None and time.monotonic() > deadline)

        prep = self.prepare(request)
        layout, motion = self.problem.layout, prep.motion
        x0, v0, L_t, p_target = prep.x0, prep.v0, prep.L_t, prep.p_target
        kappa, bounds, margin = prep.kappa, prep.bounds, prep.margin

        def run(
            nlp: TranscribedNLP | StagewiseNLP,
            key: NLPKey,
            X0: np.ndarray,
            U0: np.ndarray,
            tf0: float,
            label: str,
            max_iter: int | None = None,
            budget_status: str = STEP1_BUDGET,
            start: int = 0,
            superseded: threading.Event | None = None,
            from_solution: bool = False,
            near: bool = False,
        ) -> StepResult:
            """One solve; ``superseded``: a concurrent step-1 start, stopped (and dropped by the
            caller) once it is set, and which reports no stage of its own."""
            if superseded is None:  # (concurrent starts are announced together, in start order)
                self._say(f"{label}: {key.objective}, {key.method}, {key.nodes} nodes ...")
                progress.stage(label.split(" (t_f")[0], start)
            count = [0]

            def on_iteration(objective: float) -> None:
                count[0] += 1
                progress.iteration(objective, start)

            def step_stop() -> bool:
                return stop() or (superseded is not None and superseded.is_set()) or (max_iter is not None and count[0] >= max_iter)

            warm = {"warm": True, "near": near} if from_solution and isinstance(nlp, TranscribedNLP) else {}
            sol = nlp.solve(bounds, p_target, kappa, margin, X0, U0, tf0, should_stop=step_stop, on_iteration=on_iteration, **warm)
            dropped = superseded is not None and superseded.is_set() and not stop()
            if max_iter is not None and sol.status == STOPPED and not stop() and not dropped:
                sol = dataclasses.replace(sol, status=budget_status)
            which, end = f"  {label}: " if superseded is not None else "  ", "stopped (an earlier start converged)" if dropped else sol.status
            rows = f" (re-solved with the between-node bounds, crossed by {sol.resolved_with_rows:.2g})" if sol.resolved_with_rows else ""
            self._say(f"{which}{end}: {sol.iterations} iterations, {sol.solve_s:.2f} s, t_f = {sol.tf:.2f} s{rows}")
            return StepResult(key, sol, nlp.build_s)

        step1: StepResult | None = None
        step2: StepResult | None = None
        if warm_start is not None:
            tf0 = float(np.clip(warm_start.t[-1], request.tf_min_s, request.tf_max_s))
            X0, U0 = warm_start.at(nlp2.transcription.tau * tf0)
            # a shooting warm start not converged in a few full SQP steps will not (cold: 0.6-1.4 s)
            budget = WARM_SHOOTING_MAX_ITER if key2.method == "shooting" else WARM_MAX_ITER
            # the same start: a collocation NLP's barrier low first (a monotone one's always is)
            low_first = warm_start.converged and warm_start.same_start and isinstance(nlp2, TranscribedNLP) and key2.mu_strategy != "monotone"
            for low, most in ((True, NEAR_MAX_ITER), (False, budget)) if low_first else ((False, budget),):
                tried = run(nlp2, key2, X0, U0, tf0, "step 2 (warm start)", most, WARM_BUDGET, from_solution=warm_start.converged, near=low)
                if tried.solution.success or stop():  # (a stopped solve is answered as it stopped)
                    step2 = tried
                    break
                self._say("  the warm start did not converge" + (" from the low barrier: the usual start" if low else ": solving cold"))
        warm = step2 is not None
        if step2 is None:  # the cold pipeline (a stopped solve stops at its first iteration)
            first = tf_guess if tf_guess is not None else request.tf_guess_s
            if first is None and warm_start is not None:
                first = float(warm_start.t[-1])  # the warm start failed: its t_f is still the best guess
            if first is None:
                first = default_tf_guess(request.tf_min_s, request.tf_max_s)
            starts = start_list(first, (request.tf_min_s, request.tf_max_s), layout.planar, step1_first_guess, max_starts)

            labels = [f"step 1 (t_f guess {tf:g} s, {kind})" for tf, kind in starts]

            def step1_start(n: int, nlp: TranscribedNLP | StagewiseNLP, superseded: threading.Event | None) -> StepResult:
                """Step 1 from start ``n`` (1-based) of ``starts``, on ``nlp`` (step 1's NLP or a twin)."""
                tf0, kind = starts[n - 1]
                guess = self.coasting_guess if kind == "coasting" else self.reaching_guess
                X1 = guess(x0, p_target, nlp1.transcription.tau, tf0)
                args = (settings.step1_key, X1, np.zeros((layout.nu, nlp1.N)), tf0, labels[n - 1], step1_max_iter)
                result = run(nlp, *args, start=n, superseded=superseded)
                return dataclasses.replace(result, starts=n, tf_guesses=tuple(g for g, _ in starts[:n]))

            def ends_search(result: StepResult) -> bool:
                """The multi-start ends at this start: it converged, or failed otherwise than infeasible."""
                return result.solution.success or result.solution.status not in IPOPT_INFEASIBLE | {STEP1_BUDGET} or stop()

            def announce(wave: list[int]) -> None:
                """Starts solved side by side: said in start order (their results as they end)."""
                for n, key1 in ((n, settings.step1_key) for n in wave):
                    self._say(f"{labels[n - 1]}: {key1.objective}, {key1.method}, {key1.nodes} nodes ...")
                progress.stage("step 1", wave[0])

            instances = self.instances.of(settings.step1_key, nlp1, min(settings.step1_workers, len(starts)))
            step1 = solve_starts(len(starts), instances, step1_start, ends_search, announce)
            if step1.solution.success:
                sol1 = step1.solution

                def from_step1(nlp: TranscribedNLP | StagewiseNLP, key: NLPKey, label: str) -> StepResult:
                    """Step 2 on ``nlp`` from step 1's solution, interpolated onto its nodes."""
                    tau2 = nlp.transcription.tau
                    W = nlp1.transcription.interpolation_matrix(tau2)
                    Wu = nlp1.transcription.control_interpolation_matrix(tau2)
                    return run(nlp, key, sol1.X @ W.T, sol1.U @ Wu.T, sol1.tf, label)

                step2 = from_step1(nlp2, key2, "step 2")
                fallback = settings.fallback_key(key2.nodes)
                if not step2.solution.success and fallback is not None and not stop():
                    # the shooting SQP stalled (Gauss-Newton, docs/core_study.md): the paper's
                    # method from the same step-1 solution
                    self._say(f"  the {key2.method} step 2 did not converge ({step2.solution.status}): the paper's method takes over")
                    step2 = from_step1(self.nlp(fallback), fallback, "step 2 (fallback)")
        final = step2 if step2 is not None else step1
        assert final is not None, "a solve runs at least one step"
        target0 = motion
        if request.state_at_tf:
            # the given state is at contact: the target's state at t = 0 is it, rewound by t_f
            shifted = dataclasses.replace(request.target_state, t=final.solution.tf)
            target0 = TargetMotion(request.target_body, shifted).retimed(0.0)
        return SolveOutcome(
            request=request,
            x0=x0,
            v0=v0,
            p_target=p_target,
            L_t=L_t,
            target=target0,
            step1=step1,
            step2=step2,
            total_s=time.perf_counter() - start,
            warm_started=warm,
            cancelled=cancelled() and final.solution.status == STOPPED,
        )
