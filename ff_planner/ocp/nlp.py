"""The capture OCP transcribed into one NLP, built once and solved many times with IPOPT.

Decision vector w = (vec X, vec U, t_f) with X (nx x N) the states and U (nu x N) the
controls at the transcription's nodes. The initial state, joint/rate/torque limits and time
bounds are variable bounds; target, weights and margins are NLP parameters. Both change per
solve without rebuilding anything symbolic.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import casadi as ca
import numpy as np

from ff_planner.errors import RequestError
from ff_planner.ocp.assembled import (
    NodeFunctions,
    assemble_nlp_functions,
    compiled_nodes,
    linear_rows_function,
    node_functions,
    recalled_nodes,
    terminal_rows,
)
from ff_planner.ocp.bounds import NLPBounds, decision_bounds, row_bounds
from ff_planner.ocp.deferred_rows import BetweenNodeRows
from ff_planner.ocp.nlp_cache import NLP_FUNCTIONS, CacheMiss, NLPCache
from ff_planner.ocp.problem import CaptureProblem
from ff_planner.ocp.row_labels import RowLabels
from ff_planner.ocp.solver_calls import StopCheck as _StopCheck
from ff_planner.ocp.solver_calls import max_violation, solve_once
from ff_planner.ocp.solver_swap import CompiledLater
from ff_planner.solver_memory import tune_malloc
from ff_planner.status import IPOPT_STOPPED
from ff_planner.transcription.base import Transcription

__all__ = [
    "NLPSolution", "NLPBounds", "TranscribedNLP", "Objective", "OBJECTIVES", "ClearanceHessian", "CLEARANCE_HESSIANS",
    "ClearanceRows", "CLEARANCE_ROWS", "STOPPED", "Assembly", "ASSEMBLIES", "MU_STRATEGIES", "WARM_MU_INIT",
]

Objective = Literal["min_torque", "bolza"]
"""Step 1's min int tau^T tau (Eq. 8) or step 2's Bolza objective (Eq. 9)."""
OBJECTIVES: tuple[str, ...] = get_args(Objective)
ClearanceHessian = Literal["exact", "gauss_newton", "objective"]
"""How IPOPT's Hessian of the Lagrangian treats the constraint rows: ``exact`` (all second
derivatives), ``gauss_newton`` (the clearance rows' curvature left out, see
``TranscribedNLP._hessian_without_clearance``) or ``objective`` (every row's curvature left
out: lam_f grad^2 f only, no second derivative of the dynamics; the fast-core study, #23)."""
CLEARANCE_HESSIANS: tuple[str, ...] = get_args(ClearanceHessian)
ClearanceRows = Literal["pairs", "smooth_min"]
"""How the collision clearances enter the NLP at each node: one row per pair (``pairs``), or
one row, their smooth minimum (``smooth_min``, ``ff_planner.ocp.collision.smooth_min``:
conservative, never above the closest pair). With 85 pairs per node, the pairs are most of
the NLP's rows (and of IPOPT's KKT system); one row per node keeps the same pairs apart."""
CLEARANCE_ROWS: tuple[str, ...] = get_args(ClearanceRows)
Assembly = Literal["nodes", "expanded"]
"""How IPOPT's functions are made: ``nodes`` (default) from one node's SX derivatives, placed
by constant sparse matrices (``ff_planner.ocp.assembled``: the same values, a node's worth of
instructions to derive and store), or ``expanded``: the whole NLP inlined into SX and
differentiated by CasADi (~2 million instructions for the paper's 30-node step 2)."""
ASSEMBLIES: tuple[str, ...] = get_args(Assembly)
MuStrategy = Literal["adaptive", "monotone"]
"""IPOPT's barrier-parameter update (its ``mu_strategy``)."""
MU_STRATEGIES: tuple[str, ...] = get_args(MuStrategy)
WARM_MU_INIT = 1e-5
"""The monotone barrier's first value in a warm solve (``TranscribedNLP._warm_solver``)."""
STOPPED = IPOPT_STOPPED
"""IPOPT's status when the stop callback stopped it."""


@dataclass(frozen=True)
class NLPSolution:
    """One IPOPT solve: node states X (nx x N), controls U (nu x N), t_f [s] and statistics."""

    X: np.ndarray
    U: np.ndarray
    tf: float
    success: bool
    status: str
    iterations: int
    solve_s: float
    objective: float
    constraint_violation: float
    violations: tuple[str, ...] = ()
    """On failure: the most violated constraints, named with node and amount."""
    resolved_with_rows: float = 0.0
    """A deferred NLP's (``TranscribedNLP`` ``deferred_rows``): by how much its first solution
    crossed a between-node bound, so that this one is the NLP's with those rows (0: not)."""


class TranscribedNLP:
    """One transcription of the problem with one objective, as a CasADi ``nlpsol``."""

    def __init__(
        self,
        problem: CaptureProblem,
        transcription: Transcription,
        objective: Objective,
        *,
        tol: float,
        max_iter: int,
        verbose: bool = False,
        smoothing: float = 0.0,
        clearance_hessian: str = "exact",
        clearance_rows: str = "pairs",
        cache: NLPCache | None = None,
        fingerprint: Mapping[str, Any] | None = None,
        assembly: str = "nodes",
        compile_dir: Path | None = None,
        on_build: Callable[[str], None] | None = None,
        deferred_rows: bool = False,
        mu_strategy: str = "adaptive",
        node_recipe: str | None = None,
    ) -> None:
        """``cache`` and ``fingerprint`` (both or neither): load IPOPT's functions from the
        cache entry of ``fingerprint`` if there is a good one, else derive them and store them
        there (``ff_planner.ocp.nlp_cache``). ``self.source`` says which happened:
        ``"built"``, ``"built+stored"`` or ``"loaded"``; ``self.build_s`` is the time either took.
        ``assembly``: how the functions are made (``Assembly``); both give the same values.
        ``compile_dir``: the node functions are compiled C kept there (assembled NLPs only:
        ``ff_planner.ocp.node_code``; until they are, the NLP solves in CasADi's virtual
        machine), ``on_build`` hears what was compiled; None: all in the virtual machine.
        ``deferred_rows``: the between-node bounds are checked after each solve instead of being
        rows of IPOPT's NLP, which is solved with them only when the solution crosses one
        (``ff_planner.ocp.deferred_rows``). ``mu_strategy``: IPOPT's barrier update (``MU_STRATEGIES``).
        ``node_recipe``: the key of the node functions by what they are derived from
        (``node_code.node_recipe``): with ``compile_dir``, their compiled libraries are found by it
        without deriving them."""
        if objective not in OBJECTIVES:
            raise RequestError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        tune_malloc()  # MUMPS's work arrays stay in the process (ff_planner.solver_memory)
        if clearance_hessian not in CLEARANCE_HESSIANS:
            raise RequestError(f"clearance_hessian must be one of {list(CLEARANCE_HESSIANS)}, got {clearance_hessian!r}")
        if assembly not in ASSEMBLIES:
            raise RequestError(f"assembly must be one of {list(ASSEMBLIES)}, got {assembly!r}")
        if mu_strategy not in MU_STRATEGIES:
            raise RequestError(f"mu_strategy must be one of {list(MU_STRATEGIES)}, got {mu_strategy!r}")
        if clearance_rows not in CLEARANCE_ROWS:
            raise RequestError(f"clearance_rows must be one of {list(CLEARANCE_ROWS)}, got {clearance_rows!r}")
        self.clearance_rows = clearance_rows
        self.problem = problem
        self.transcription = transcription
        self.objective = objective
        layout = problem.layout
        N = transcription.nodes
        self.nx, self.nu, self.N = layout.nx, layout.nu, N
        X = ca.MX.sym("X", layout.nx, N)
        U = ca.MX.sym("U", layout.nu, N)
        tf = ca.MX.sym("tf")
        p_target = ca.MX.sym("p_target", problem.n_target)
        kappa = ca.MX.sym("kappa", 3)
        margin = ca.MX.sym("margin")
        tau = transcription.tau
        times = ca.DM(tau).T * tf

        P = ca.repmat(p_target, 1, N)
        F = problem.dynamics.map(N)(X, U, P)
        defects = transcription.defects(X, F, tf)
        xf = X[:, -1]
        if objective == "min_torque":
            J = transcription.integral(problem.torque_cost.map(N)(U), tf)
        else:
            running = problem.bolza_running.map(N)(X, U, ca.repmat(kappa, 1, N))
            J = problem.bolza_terminal(xf, p_target, kappa) + transcription.integral(running, tf)
        if smoothing > 0:
            # eps int |du/dt|^2 dt ~ eps sum_k |u_{k+1} - u_k|^2 / (t_f dtau_k)
            dtau = ca.DM(np.diff(tau)).T
            J = J + smoothing * ca.sum2(ca.sum1(ca.diff(U, 1, 1) ** 2) / dtau) / tf
        clearance = problem.clearance if clearance_rows == "pairs" else problem.clearance_min
        clear = clearance.map(N)(X, times, ca.repmat(tf, 1, N), P, ca.repmat(margin, 1, N))
        blocks = [
            ("defects", ca.vec(defects)),
            *((name, row(xf, tf, p_target)) for name, row in terminal_rows(problem).items()),
            ("clearance", ca.vec(clear)),
        ]
        # Bounds between the nodes (the polynomial interpolant can overshoot node bounds).
        C = transcription.control_equalities()
        if C is not None:
            blocks.append(("control", ca.vec(U @ ca.DM(C).T)))
        mid = transcription.between_nodes
        self.n_mid = len(mid)
        if self.n_mid:
            Wm = ca.DM(transcription.interpolation_matrix(mid))
            Wu = ca.DM(transcription.control_interpolation_matrix(mid))
            blocks.append(("mid_arm", ca.vec(X[layout.arm_s.start :, :] @ Wm.T)))
            blocks.append(("mid_tau", ca.vec(U @ Wu.T)))
        self._slices: dict[str, slice] = {}
        start = 0
        for name, expr in blocks:
            self._slices[name] = slice(start, start + expr.numel())
            start += expr.numel()
        g = ca.vertcat(*(e for _, e in blocks))
        self.ng = start
        """Rows of g (all of them: bounds, labels and solutions have them, deferred or not)."""
        self._deferred: BetweenNodeRows | None = None
        solved = blocks
        if deferred_rows and self.n_mid:
            arm = slice(layout.arm_s.start, layout.nx)
            Wm, Wu = transcription.interpolation_matrix(mid), transcription.control_interpolation_matrix(mid)
            self._deferred = BetweenNodeRows(Wm, Wu, arm, self._slices)
            solved = BetweenNodeRows.core(blocks)
            self._make_full: Callable[[], TranscribedNLP] = functools.partial(
                TranscribedNLP, problem, transcription, objective, tol=tol, max_iter=max_iter, verbose=verbose, smoothing=smoothing,
                clearance_hessian=clearance_hessian, clearance_rows=clearance_rows, assembly=assembly, compile_dir=compile_dir,
                on_build=on_build, mu_strategy=mu_strategy, node_recipe=node_recipe,
            )  # fmt: skip
        self._full: TranscribedNLP | None = None  # a deferred NLP's fallback with the rows (_full_nlp)
        self._ng_solved = sum(e.numel() for _, e in solved)
        self._row_blocks = [(name, expr.numel()) for name, expr in solved]
        self._linear_rows = linear_rows_function(solved, X, U, tf)
        w = ca.vertcat(ca.vec(X), ca.vec(U), tf)
        params = ca.vertcat(p_target, kappa, margin)
        self._expressions = (w, params, J, g)
        if solved is not blocks:
            g = ca.vertcat(*(e for _, e in solved))  # IPOPT's rows
        self._stop_check = _StopCheck(w.numel(), self._ng_solved, params.numel())
        opts: dict[str, Any] = {
            "iteration_callback": self._stop_check,
            "expand": True,
            "print_time": False,
            "ipopt.print_level": 5 if verbose else 0,
            "ipopt.sb": "yes",
            "ipopt.tol": tol,
            "ipopt.acceptable_tol": max(10 * tol, 1e-4),
            "ipopt.constr_viol_tol": tol,
            "ipopt.max_iter": max_iter,
            "ipopt.linear_solver": "mumps",
            "ipopt.mu_strategy": mu_strategy,
            # the parameters' multipliers are never used: their function (a second Lagrangian
            # gradient, with respect to p) is neither built nor cached
            "calc_lam_p": False,
            "no_nlp_grad": True,
        }
        name = f"capture_{transcription.name}_{N}_{objective}"
        self._name, self._sizes = name, (w.numel(), params.numel())
        self._options = {k: v for k, v in opts.items() if k != "iteration_callback"}
        self.compiled = False
        """Whether the node functions are compiled C (``ff_planner.ocp.node_code``)."""
        self._later = CompiledLater()
        self._twin_of: TranscribedNLP | None = None
        self._warm: tuple[ca.Function, ca.Function] | None = None  # (made from, warm solver): _warm_solver
        t0 = time.perf_counter()
        self.source = "built"
        loaded: dict[str, ca.Function] | None = None
        if cache is not None and fingerprint is not None:
            try:
                loaded = cache.load(fingerprint, {"nx": w.numel(), "np": params.numel(), "ng": self._ng_solved})
            except CacheMiss:
                loaded = None
        if loaded is not None:
            self.solver = self._solver_from(name, loaded, w.numel(), params.numel(), opts)
            self.source = "loaded"
        elif assembly == "nodes":
            ready = recalled_nodes(compile_dir, node_recipe, on_build) if compile_dir is not None and node_recipe else None
            if ready is None:
                nodes = node_functions(problem, objective, clearance_hessian=clearance_hessian, clearance_rows=clearance_rows)
                ready = compiled_nodes(nodes, compile_dir, build=False, recipe=node_recipe) if compile_dir is not None else None
            assemble = functools.partial(
                assemble_nlp_functions, problem, transcription, objective, smoothing=smoothing, clearance_hessian=clearance_hessian,
                clearance_rows=clearance_rows, row_blocks=self._row_blocks, linear_rows=self._linear_rows,
            )  # fmt: skip
            self.solver = self._solver_from(name, assemble(nodes=ready or nodes), w.numel(), params.numel(), opts)
            self.compiled = ready is not None
            if compile_dir is not None and ready is None:
                self._compile_later(nodes, compile_dir, assemble, on_build, node_recipe)
            self._store(cache, fingerprint, t0)
        else:
            nlp: dict[str, ca.MX] | ca.Function = {"x": w, "f": J, "g": g, "p": params}
            if clearance_hessian in ("gauss_newton", "objective"):
                # expanded once, for the custom Hessian and for IPOPT's other functions alike
                nlp = ca.Function("nlp", [w, params], [J, g], ["x", "p"], ["f", "g"]).expand()
                opts["hess_lag"] = self._hessian_without_clearance(nlp, every_row=clearance_hessian == "objective")
            self.solver = ca.nlpsol(name, "ipopt", nlp, opts)
            self._store(cache, fingerprint, t0)
        self.build_s = time.perf_counter() - t0
        self._labels = RowLabels(problem, transcription, self._slices, clearance_rows)

    def _compile_later(
        self, nodes: NodeFunctions, directory: Path, assemble: Callable[..., dict], on_build: Callable[[str], None] | None, recipe: str | None
    ) -> None:
        """Compile the node functions in the background (``CompiledLater``)."""

        def make() -> ca.Function | None:
            done = compiled_nodes(nodes, directory, on_build, recipe=recipe)
            opts = {**self._options, "iteration_callback": self._stop_check}
            return None if done is None else self._solver_from(self._name, assemble(nodes=done), *self._sizes, opts)

        self._later.start(make, self._name, on_build)

    def wait_compiled(self, timeout_s: float | None = None) -> bool:
        """Wait for the background compilation (if any); True if the NLP now solves compiled."""
        self._later.wait(timeout_s)
        self._adopt_compiled()
        return self.compiled

    def _adopt_compiled(self) -> None:
        """Solve with the compiled node functions from now on if they became ready (for a twin:
        if the NLP it is a twin of has taken them)."""
        solver = self._later.take()
        if solver is not None:
            self.solver, self.compiled = solver, True
        elif self._twin_of is not None and self._twin_of.compiled and not self.compiled:
            self._solve_like(self._twin_of)

    def describe(self) -> str:
        """How this NLP was made, for the progress log."""
        if self.source == "loaded":
            return f"  loaded from the NLP cache in {self.build_s:.1f} s"
        if self.source == "built+stored":
            return f"  built in {self.build_s:.1f} s (including storing it in the NLP cache)"
        return f"  built in {self.build_s:.1f} s"

    def _store(self, cache: NLPCache | None, fingerprint: Mapping[str, Any] | None, t0: float) -> None:
        """Keep the solver's functions in the cache entry of ``fingerprint`` (if any)."""
        if cache is None or fingerprint is None:
            return
        built_s = time.perf_counter() - t0
        stored = cache.store(fingerprint, {n: self.solver.get_function(n) for n in NLP_FUNCTIONS}, built_s)
        if stored is not None:
            self.source = "built+stored"

    def twin(self) -> TranscribedNLP:
        """Another IPOPT instance on this NLP's functions, for a solve that runs at the same
        time as one of this (``solve`` is not re-entrant: each instance has its own iteration
        callback and IPOPT work memory). Nothing is derived or loaded: the functions are
        this one's, shared (a CasADi evaluation releases Python's GIL, so two instances
        solve on two cores). Options, bounds and rows are this one's: a solve from the
        same guess gives the same iterates. A twin made before this NLP's node functions are
        compiled takes them at its first solve after this one has (``_adopt_compiled``)."""
        self._adopt_compiled()
        other = copy.copy(self)
        other._later = CompiledLater()
        other._twin_of = self
        other._stop_check = _StopCheck(self._sizes[0], self._ng_solved, self._sizes[1])
        other._full = None  # a fallback of its own: a solve is not re-entrant
        other._solve_like(self)
        return other

    def _solve_like(self, source: TranscribedNLP) -> None:
        """This instance's IPOPT on ``source``'s current functions (its own iteration callback)."""
        self.solver = self._instance(source.solver, "twin")
        self.compiled = source.compiled

    def _instance(self, solver: ca.Function, suffix: str, **options: Any) -> ca.Function:
        """Another IPOPT on ``solver``'s functions, with this instance's iteration callback and
        options (``options`` on top, e.g. ``"ipopt.mu_init"``)."""
        functions = {n: solver.get_function(n) for n in NLP_FUNCTIONS}
        opts = {**self._options, "iteration_callback": self._stop_check, **options}
        return self._solver_from(f"{self._name}_{suffix}", functions, *self._sizes, opts)

    @staticmethod
    def _solver_from(name: str, functions: Mapping[str, ca.Function], nx: int, n_p: int, opts: dict[str, Any]) -> ca.Function:
        """IPOPT on functions loaded from the cache: its objective and constraints call the
        loaded f and g, and the derivatives are the loaded ones (nothing is differentiated)."""
        x, p = ca.MX.sym("x", nx), ca.MX.sym("p", n_p)
        oracle = ca.Function("nlp", [x, p], [functions["nlp_f"](x, p), functions["nlp_g"](x, p)], ["x", "p"], ["f", "g"])
        opts = dict(opts)
        opts.update(
            expand=False,
            grad_f=functions["nlp_grad_f"],
            jac_g=functions["nlp_jac_g"],
            hess_lag=functions["nlp_hess_l"],
        )
        return ca.nlpsol(name, "ipopt", oracle, opts)

    def _hessian_without_clearance(self, nlp: ca.Function, every_row: bool = False) -> ca.Function:
        """IPOPT's Hessian of the Lagrangian, lam_f grad^2 f + sum_i lam_g,i grad^2 g_i, with
        the clearance rows' terms left out (upper triangle, SX).

        The clearance rows (sphere pairs, the target and the grasp feature at every node) are
        most of the NLP's second derivatives, yet inactive almost everywhere, where their
        multipliers vanish at the solution; leaving them out keeps Newton's convergence there
        and makes each iteration cheaper. Where a clearance is active the step is no longer a
        Newton step (linear rather than quadratic convergence near the solution), but the
        first-order conditions IPOPT stops on are unchanged: the solution is a KKT point of
        the same NLP. ``nlp``: (x, p) -> (f, g), expanded to SX. ``every_row``: all rows'
        terms left out, lam_f grad^2 f only (a constrained Gauss-Newton step)."""
        ws, ps = ca.SX.sym("w", nlp.size1_in(0)), ca.SX.sym("p", nlp.size1_in(1))
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", self._ng_solved)
        f_s, g_s = nlp(ws, ps)
        keep = np.ones(self._ng_solved)
        keep[self._slices["clearance"]] = 0.0
        if every_row:
            keep[:] = 0.0
        lagrangian = lam_f * f_s + ca.dot(lam_g * ca.DM(keep), g_s)
        H = ca.triu(ca.hessian(lagrangian, ws)[0])
        return ca.Function("hess_lag", [ws, ps, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def functions(self) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
        """(f, grad f, g, jac g) of the NLP as CasADi functions of (w, params), exact
        derivatives (for solvers other than IPOPT, e.g. the bench's SLSQP)."""
        w, params, J, g = self._expressions
        f = ca.Function("f", [w, params], [J]).expand()
        grad = ca.Function("grad_f", [w, params], [ca.gradient(J, w)]).expand()
        gf = ca.Function("g", [w, params], [g]).expand()
        jac = ca.Function("jac_g", [w, params], [ca.jacobian(g, w)]).expand()
        return f, grad, gf, jac

    def decision_vector(self, X: np.ndarray, U: np.ndarray, tf: float) -> np.ndarray:
        """w = (vec X, vec U, t_f)."""
        return np.concatenate([np.asarray(X).ravel(order="F"), np.asarray(U).ravel(order="F"), [tf]])

    def bounds_arrays(self, b: NLPBounds) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbw, ubw, lbg, ubg) of one solve."""
        return self._bounds(b)

    def _bounds(self, b: NLPBounds) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        arm = slice(self.problem.layout.arm_s.start, self.nx)
        return (*decision_bounds(b, self.N), *row_bounds(b, self.ng, self._slices, self.n_mid, arm))

    def solve(
        self,
        bounds: NLPBounds,
        p_target: np.ndarray,
        kappa: np.ndarray,
        margin: float,
        X0: np.ndarray,
        U0: np.ndarray,
        tf0: float,
        *,
        should_stop: Callable[[], bool] | None = None,
        on_iteration: Callable[[float], None] | None = None,
        warm: bool = False,
        near: bool = False,
    ) -> NLPSolution:
        """Solve from the guess (X0, U0, tf0); ``should_stop()``, asked at every iteration,
        stops IPOPT with status ``STOPPED`` when true; ``on_iteration(f)`` is told each
        iteration's objective (an observer that raises is dropped, the solve goes on). ``warm``:
        the guess is a converged solution of a nearby request: an NLP with the monotone barrier
        then starts it at ``WARM_MU_INIT`` (``_warm_solver``); ``near`` (with ``warm``): of a
        request for the same start, so any NLP does. Not re-entrant: one solve at a time."""
        self._adopt_compiled()
        arrays = self._bounds(bounds)
        lbg, ubg = arrays[2], arrays[3]
        params = np.concatenate([p_target, kappa, [margin]])
        w0 = self.decision_vector(X0, U0, tf0)
        solved = (arrays[0], arrays[1], lbg[: self._ng_solved], ubg[: self._ng_solved])
        solver = self._warm_solver() if warm and (near or self._options["ipopt.mu_strategy"] == "monotone") else self.solver
        guess = (bounds, p_target, kappa, margin, X0, U0, tf0)
        res, stats, solve_s = solve_once(solver, self._stop_check, w0, solved, params, should_stop, on_iteration)
        w = res["x"].full().ravel()
        nX = self.nx * self.N
        X = w[:nX].reshape((self.nx, self.N), order="F")
        U = w[nX : nX + self.nu * self.N].reshape((self.nu, self.N), order="F")
        g = res["g"].full().ravel()
        success = bool(stats.get("success", False))
        if self._deferred is not None:
            between = self._deferred.values(X, U)
            g = np.concatenate([g, between])
            crossed = self._deferred.violation(between, lbg, ubg)
            if success and crossed > self._options["ipopt.constr_viol_tol"]:
                again = self._full_nlp().solve(*guess, should_stop=should_stop, on_iteration=on_iteration, warm=warm, near=near)
                first = int(stats.get("iter_count", 0))
                return dataclasses.replace(again, iterations=again.iterations + first, solve_s=again.solve_s + solve_s, resolved_with_rows=crossed)
        viol = max_violation(g, lbg, ubg)
        return NLPSolution(
            X=X,
            U=U,
            tf=float(w[-1]),
            success=success,
            status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            solve_s=solve_s,
            objective=float(res["f"]),
            constraint_violation=viol,
            violations=() if success else tuple(self.most_violated(g, lbg, ubg)),
        )

    def _warm_solver(self) -> ca.Function:
        """IPOPT on this NLP's functions, monotone barrier from ``WARM_MU_INIT``: from a converged
        neighbour the usual 0.1 pushed the iterates off it (2026-12-24: six stretched step 2s
        from their solutions, 25-69 iterations from 0.1, 9-14 from 1e-5; the paper cases re-planned
        for the same start, spin x1.003-1.02: 15-21 where the adaptive start took 23-96 and went
        cold in 5 of 8; but a window search at another start converged from 0.1, not from 1e-5:
        ``solve``'s ``near``). Made at first use and after a swap to compiled functions."""
        held = self._warm
        if held is None or held[0] is not self.solver:
            low = {"ipopt.mu_strategy": "monotone", "ipopt.mu_init": WARM_MU_INIT}
            held = self._warm = (self.solver, self._instance(self.solver, "warm", **low))
        return held[1]

    def _full_nlp(self) -> TranscribedNLP:
        """This NLP with the between-node rows (a deferred NLP's fallback), built at first use
        (each twin builds its own)."""
        if self._full is None:
            self._full = self._make_full()
        return self._full

    def most_violated(self, g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray, top: int = 5) -> list[str]:
        """The ``top`` most violated constraints at ``g``: name, node and amount (``RowLabels``)."""
        return self._labels.most_violated(g, lbg, ubg, top)
