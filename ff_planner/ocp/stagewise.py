"""The capture OCP by multiple shooting in stage-wise form, for structure-exploiting solvers
(a candidate core of the fast-core study, issue #23).

The same problem as ``ff_planner.ocp.shooting`` (RK4 on piecewise-linear torques, the same rows
and objectives), written as a standard discrete-time OCP so that a Riccati-based QP solver
(HPIPM, inside CasADi's ``sqpmethod``) can exploit its stages:

* stage state z_k = (x_k, u_k, T) (nz = nx + nu + 1): the chaser state, the torque at knot k
  and the duration T = t_f carried along (T_{k+1} = T_k);
* stage control c_k = u_{k+1}, the torque at the next knot (k = 0 .. N-1);
* dynamics z_{k+1} = (Phi(x_k, u_k, c_k, T / N), c_k, T) with Phi the RK4 steps of
  ``shooting.rk4_stage``;
* path rows of interval k = 0 .. N-1: the arm's joint rates after each inner RK4 step within
  the rate limits (``rk4_stage``'s ``inner_rates``: between knots 0.36 s apart a rate arc at
  its limit bulged by 6 % on the paper's S/C); at knots 1 .. N: the clearances at
  t_k = k T / N; at knot N also the grasp rows, Eq. 6 and the kinetic-energy bound (as
  ``shooting``);
* decision vector w = (z_0, c_0, z_1, c_1, ..., z_{N-1}, c_{N-1}, z_N), rows
  (gap_0, path_0, gap_1, path_1, ..., path_N): HPIPM's layout (nx, nu, ng per stage).

Objective: a sum of convex outer functions of inner functions of one stage each,
  J = sum_i phi_i(r_i(z_k, c_k)),
the torque integral exact for linear pieces, h / 3 (|a|^2 + a.b + |b|^2) = |sqrt(h/3)(a + b/2)|^2
+ |sqrt(h/3) (sqrt(3)/2) b|^2 (h = T / N), the rates by the trapezoidal rule, and the Mayer
term kappa_1 sqrt(|w_b(t_f)|^2 + eps^2). The Hessian given to the solver is the generalized
Gauss-Newton one, sum_i J_i^T grad^2 phi_i J_i: positive semi-definite, block-diagonal by
stage, with no second derivative of the dynamics or of any row; a small multiple of the
identity (``REGULARISATION``) makes each QP strictly convex. The KKT point is that of the
same NLP.

``sqp_hpipm`` takes full steps by default (``line_search`` False: no merit-function line
search). From the trapezoidal step 1 full steps converge on both paper cases, and on Vega they
reach the optimum IPOPT finds on the same problem (J 3.833) where the line search stopped at
another (J 4.083). Full steps are not globally convergent: when they fail, ``fallback`` runs
from the same guess: the line-search SQP (default), IPOPT on the same NLP and Hessian, or
nothing. Measured on a newer estimate of the paper's cases (target 0.2 s later, spin x 1.02): on S/C
80 full steps converged (66) where 40 did not and neither the line search (300) nor IPOPT (557)
from the same guess did; on Vega full steps failed, the line search converged (2.3-3.7 s cold),
IPOPT too (2.7 s). The SQP is fragile on this change; the paper method's IPOPT took 2.7-3.5 s.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from ff_planner.errors import RequestError
from ff_planner.ocp.bounds import NLPBounds
from ff_planner.ocp.compiled import compiled_stage
from ff_planner.ocp.nlp import NLPSolution, Objective
from ff_planner.ocp.problem import EQ6_EPS, OMEGA_EPS, CaptureProblem
from ff_planner.ocp.shooting import rk4_stage, time_split
from ff_planner.ocp.solver_calls import StopCheck as _StopCheck
from ff_planner.ocp.solver_calls import max_violation, solve_once
from ff_planner.transcription.rk4_shooting import RK4Shooting

__all__ = ["StagewiseNLP", "STAGEWISE_SOLVERS"]

REGULARISATION = 1e-8
STAGEWISE_SOLVERS = ("sqp_hpipm", "ipopt")
FALLBACKS = ("ipopt", "line_search", "none")
FALLBACK_MAX_ITER = 300
"""Iterations of the fallback (on the same NLP, the same Gauss-Newton Hessian)."""
RATE_MARGIN = 0.985
"""The joint-rate bounds at the knots and at the inner RK4 points are this fraction of the
request's (already 0.5 % inside the limits): between points 90 ms apart a rate arc at its
bound still bulged by 1.1 % on the paper's S/C wrist (measured), so the NLP keeps 2 % off."""
HPIPM_OPTIONS: dict[str, Any] = {"mode": "balance"}
"""HPIPM's interior point in its ``balance`` mode: 4-6 ms per QP here; ``robust`` took 9 ms and
``speed`` did not converge on the paper's S/C case."""


class StagewiseNLP:
    """The capture OCP in stage-wise multiple-shooting form (module text), one objective.

    ``solve`` takes and returns the states and torques at the N + 1 knots as
    ``ff_planner.ocp.shooting.ShootingNLP`` does."""

    def __init__(
        self,
        problem: CaptureProblem,
        objective: Objective,
        *,
        intervals: int = 20,
        substeps: int = 4,
        solver: str = "sqp_hpipm",
        clearance_rows: str = "pairs",
        tol: float = 1e-6,
        max_iter: int = 200,
        verbose: bool = False,
        compiled: bool = False,
        line_search: bool = False,
        fallback: str = "line_search",
        on_build: Callable[[str], None] | None = None,
    ) -> None:
        if objective not in ("min_torque", "bolza"):
            raise RequestError(f"objective must be min_torque or bolza, got {objective!r}")
        if solver not in STAGEWISE_SOLVERS:
            raise RequestError(f"solver must be one of {list(STAGEWISE_SOLVERS)}, got {solver!r}")
        if fallback not in FALLBACKS:
            raise RequestError(f"fallback must be one of {list(FALLBACKS)}, got {fallback!r}")
        if clearance_rows not in ("pairs", "smooth_min"):
            raise RequestError(f"clearance_rows must be pairs or smooth_min, got {clearance_rows!r}")
        if intervals < 2 or substeps < 1:
            raise RequestError(f"intervals must be >= 2 and substeps >= 1, got {intervals} and {substeps}")
        t0 = time.perf_counter()
        self.problem, self.objective, self.solver_name = problem, objective, solver
        self._fallback: ca.Function | None = None
        self._fallback_name = ""
        layout = problem.layout
        N, nx, nu = intervals, layout.nx, layout.nu
        nz = nx + nu + 1
        self.nx, self.nu, self.nz, self.intervals, self.N = nx, nu, nz, N, N + 1
        self.transcription = RK4Shooting(N + 1)
        """The knots and the torque interpolant (``ff_planner.transcription.rk4_shooting``)."""
        self.tau = self.transcription.tau
        self.source = "built"
        """As ``TranscribedNLP.source``: the stage-wise NLP is not kept in the NLP cache (its
        compiled stage is, ``ff_planner.ocp.compiled``)."""
        p_target, kappa, margin = ca.SX.sym("p_target", problem.n_target), ca.SX.sym("kappa", 3), ca.SX.sym("margin")
        params = ca.vertcat(p_target, kappa, margin)
        Z = [ca.SX.sym(f"z{k}", nz) for k in range(N + 1)]
        C = [ca.SX.sym(f"c{k}", nu) for k in range(N)]
        w = ca.vertcat(*[v for k in range(N + 1) for v in ([Z[k], C[k]] if k < N else [Z[k]])])
        self.nw = w.numel()
        self.substeps = substeps
        self.n_inner = nu * (substeps - 1)
        """Rate rows per interval: the arm's joint rates after each inner RK4 step."""
        self.compiled = compiled
        if compiled:
            # the rows call the compiled stage (and, through CasADi, its compiled Jacobian);
            # the symbolic stage is never inlined 20 times, so building stays short
            Zm = [ca.MX.sym(f"z{k}", nz) for k in range(N + 1)]
            Cm = [ca.MX.sym(f"c{k}", nu) for k in range(N)]
            wm = ca.vertcat(*[v for k in range(N + 1) for v in ([Zm[k], Cm[k]] if k < N else [Zm[k]])])
            pm = ca.MX.sym("p", params.numel())
            self._stage = compiled_stage(problem, substeps, inner_rates=True, on_build=on_build)
            g, self.ng_stage = self._rows(Zm, Cm, pm[: problem.n_target], pm[-1], self._stage, clearance_rows)
            self.rows = ca.Function("rows", [wm, pm], [g], ["x", "p"], ["g"])
        else:
            self._stage = rk4_stage(problem, substeps, inner_rates=True)
            g, self.ng_stage = self._rows(Z, C, p_target, margin, self._stage, clearance_rows)
            self.rows = ca.Function("rows", [w, params], [g], ["x", "p"], ["g"])
        """The rows g(w, p), as the solver evaluates them."""
        self.ng = g.numel()
        # objective: sum_i phi_i(r_i), phi = |.|^2 for the torques and rates, the Mayer term
        squares: list[ca.SX] = []
        k3 = kappa[2] if objective == "bolza" else ca.SX(1)
        for k in range(N + 1):
            x, u, T = Z[k][:nx], Z[k][nx : nx + nu], Z[k][nx + nu]
            h = T / N
            if objective == "bolza":
                weight = 0.5 if k in (0, N) else 1.0
                squares.append(ca.sqrt(kappa[1] * h * weight) * x[layout.arm_v])
            if k < N:
                c = C[k]
                squares.append(ca.sqrt(k3 * h / 3) * (u + c / 2))
                squares.append(ca.sqrt(k3 * h / 3) * (np.sqrt(3) / 2) * c)
        r = ca.vertcat(*squares)
        J = ca.dot(r, r)
        if objective == "bolza":
            w_b = _base_rate(problem, Z[N][:nx], p_target)
            J = J + kappa[0] * ca.sqrt(ca.dot(w_b, w_b) + OMEGA_EPS**2)
        # the generalized Gauss-Newton Hessian: 2 J_r' J_r + J_w' grad^2 phi J_w (phi: the Mayer
        # term as a function of w_b, convex), block-diagonal by stage
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", self.ng)
        Jr = ca.jacobian(r, w)
        H = 2 * (Jr.T @ Jr)
        if objective == "bolza":
            wb = ca.SX.sym("wb", w_b.numel())
            phi_h = ca.hessian(kappa[0] * ca.sqrt(ca.dot(wb, wb) + OMEGA_EPS**2), wb)[0]
            Jw = ca.jacobian(w_b, w)
            H = H + Jw.T @ ca.substitute(phi_h, wb, w_b) @ Jw
        self.gauss_newton = ca.Function("gauss_newton_hessian", [w, params], [H], ["x", "p"], ["H"])
        """The objective's generalized Gauss-Newton Hessian at (w, p), without the regularisation."""
        H = lam_f * H + REGULARISATION * ca.SX.eye(self.nw)
        if compiled:
            f_fn = ca.Function("f", [w, params], [J])
            nlp: dict[str, Any] = {"x": wm, "p": pm, "f": f_fn(wm, pm), "g": g}
        else:
            nlp = {"x": w, "p": params, "f": J, "g": g}
        self._slices_N = self._terminal_slices(problem)
        self._stop_check = _StopCheck(self.nw, self.ng, params.numel())
        common: dict[str, Any] = {"iteration_callback": self._stop_check, "print_time": False, "calc_lam_p": False, "no_nlp_grad": True}
        name = f"capture_stagewise_{N}x{substeps}_{objective}"
        hess_full = ca.Function("hess_lag", [w, params, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
        hess_triu = ca.Function("hess_lag", [w, params, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        ipopt_opts = dict(common)
        ipopt_opts.update({
            "hess_lag": hess_triu, "ipopt.print_level": 5 if verbose else 0, "ipopt.sb": "yes", "ipopt.tol": tol,
            "ipopt.acceptable_tol": max(10 * tol, 1e-4), "ipopt.constr_viol_tol": tol, "ipopt.max_iter": max_iter,
            "ipopt.linear_solver": "mumps", "ipopt.mu_strategy": "adaptive",
        })  # fmt: skip
        if solver == "sqp_hpipm":
            opts = dict(common)
            opts.update({
                "hess_lag": hess_full, "qpsol": "hpipm", "max_iter": max_iter, "tol_pr": tol, "tol_du": max(tol, 1e-6),
                "print_header": verbose, "print_iteration": verbose, "print_status": verbose, "error_on_fail": False,
                "max_iter_ls": 3 if line_search else 0,
                "qpsol_options": {
                    "N": N, "nx": [nz] * (N + 1), "nu": [nu] * N + [0], "ng": self.ng_stage,
                    "error_on_fail": False, "print_time": False, "hpipm": HPIPM_OPTIONS,
                },
            })  # fmt: skip
            self.solver = ca.nlpsol(f"{name}_sqp", "sqpmethod", nlp, opts)
            self._fallback_name = "line-search SQP" if fallback == "line_search" else "IPOPT"
            if fallback == "line_search":
                self._fallback = ca.nlpsol(f"{name}_sqp_ls", "sqpmethod", nlp, {**opts, "max_iter_ls": 3, "max_iter": FALLBACK_MAX_ITER})
            elif fallback == "ipopt":
                self._fallback = ca.nlpsol(f"{name}_ipopt", "ipopt", nlp, {**ipopt_opts, "ipopt.max_iter": FALLBACK_MAX_ITER})
        elif solver == "ipopt":
            self.solver = ca.nlpsol(f"{name}_ipopt", "ipopt", nlp, ipopt_opts)
        self._last_solver = self.solver
        self.build_s = time.perf_counter() - t0
        self._last_solve_s = 0.0

    def _rows(self, Z: list, C: list, p_target: Any, margin: Any, stage: ca.Function, clearance_rows: str) -> tuple[Any, list[int]]:
        """The rows (gap_0, path_0, ..., path_N) and the path rows' count per stage."""
        problem, nx, nu, N = self.problem, self.nx, self.nu, self.intervals
        clearance = problem.clearance if clearance_rows == "pairs" else problem.clearance_min
        rows, sizes = [], []
        xs = ca.horzcat(*[Z[k][:nx] for k in range(N)])
        us = ca.horzcat(*[Z[k][nx : nx + nu] for k in range(N)])
        cs = ca.horzcat(*C)
        hs = ca.horzcat(*[Z[k][nx + nu] / N for k in range(N)])
        nxt_all, inner_all = stage.map(N)(xs, us, cs, hs, ca.repmat(p_target, 1, N))
        m = self.substeps - 1
        for k in range(N + 1):
            x, T = Z[k][:nx], Z[k][nx + nu]
            path = []
            if k < N and m:
                path.append(ca.vec(inner_all[:, k * m : (k + 1) * m]))
            if k >= 1:
                path.append(clearance(x, k * T / N, T, p_target, margin))
            if k == N:
                path += [
                    problem.grasp_equality(x, T, p_target),
                    problem.grasp_alignment(x, T, p_target),
                    problem.grasp_full(x, T, p_target),
                    problem.grasp_full_alignment(x, T, p_target),
                    problem.eq6(x, p_target),
                    problem.kinetic_energy(x, p_target),
                ]
            if k < N:
                rows.append(ca.vertcat(nxt_all[:, k], C[k], T) - Z[k + 1])
            block = ca.vertcat(*path) if path else type(x)(0, 1)
            sizes.append(block.numel())
            rows.append(block)
        return ca.vertcat(*rows), sizes

    def _terminal_slices(self, problem: CaptureProblem) -> dict[str, slice]:
        """Row slices (within the last stage's path rows) of the terminal blocks."""
        n_clear = self.ng_stage[-1] - sum(self._terminal_sizes(problem))
        names = ["grasp", "alignment", "grasp_full", "full_alignment", "eq6", "kinetic_energy"]
        out, start = {"clearance": slice(0, n_clear)}, n_clear
        for name, size in zip(names, self._terminal_sizes(problem), strict=True):
            out[name] = slice(start, start + size)
            start += size
        return out

    def _terminal_sizes(self, problem: CaptureProblem) -> list[int]:
        fs = (problem.grasp_equality, problem.grasp_alignment, problem.grasp_full, problem.grasp_full_alignment)
        return [f.size1_out(0) for f in fs] + [problem.eq6.size1_out(0), problem.kinetic_energy.size1_out(0)]

    # -- numeric layout ---------------------------------------------------------------------
    def decision_vector(self, X: np.ndarray, U: np.ndarray, tf: float) -> np.ndarray:
        parts: list[np.ndarray] = []
        for k in range(self.intervals + 1):
            parts += [X[:, k], U[:, k], np.array([tf])]
            if k < self.intervals:
                parts.append(U[:, k + 1])
        return np.concatenate(parts)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        nx, nu, nz = self.nx, self.nu, self.nz
        X, U = np.zeros((nx, self.N)), np.zeros((nu, self.N))
        off = 0
        for k in range(self.N):
            X[:, k], U[:, k] = w[off : off + nx], w[off + nx : off + nx + nu]
            tf = float(w[off + nz - 1])
            off += nz + (nu if k < self.intervals else 0)
        return X, U, tf

    def _rate_margin(self, b: NLPBounds) -> NLPBounds:
        """``b`` with the joint-rate bounds times ``RATE_MARGIN``, never tighter than the start."""
        rates = self.problem.layout.arm_v
        lower, upper = b.x_lower.copy(), b.x_upper.copy()
        lower[rates] = np.minimum(RATE_MARGIN * lower[rates], b.x0[rates])
        upper[rates] = np.maximum(RATE_MARGIN * upper[rates], b.x0[rates])
        return dataclasses.replace(b, x_lower=lower, x_upper=upper)

    def bounds_arrays(self, b: NLPBounds) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        lo: list[np.ndarray] = []
        hi: list[np.ndarray] = []
        b = self._rate_margin(b)
        for k in range(self.N):
            xl, xu = (b.x0, b.x0) if k == 0 else (b.x_lower, b.x_upper)
            lo += [xl, -b.u_limit, np.array([b.tf_min])]
            hi += [xu, b.u_limit, np.array([b.tf_max])]
            if k < self.intervals:
                lo.append(-b.u_limit)
                hi.append(b.u_limit)
        lbg_parts, ubg_parts = [], []
        for k in range(self.N):
            if k < self.intervals:
                lbg_parts.append(np.zeros(self.nz))
                ubg_parts.append(np.zeros(self.nz))
            n = self.ng_stage[k]
            lo_k, hi_k = np.zeros(n), np.full(n, np.inf)
            if k < self.intervals and self.n_inner:
                rates = self.problem.layout.arm_v
                lo_k[: self.n_inner] = np.tile(b.x_lower[rates], self.substeps - 1)
                hi_k[: self.n_inner] = np.tile(b.x_upper[rates], self.substeps - 1)
            if k == self.intervals:
                s = self._slices_N
                lo_k[s["grasp"]] = hi_k[s["grasp"]] = 0.0
                if not b.full_grasp:
                    lo_k[s["grasp_full"]], hi_k[s["grasp_full"]] = -np.inf, np.inf
                    lo_k[s["full_alignment"]] = -np.inf
                else:
                    hi_k[s["grasp_full"]] = 0.0
                if b.eq6:
                    lo_k[s["eq6"]] = -np.inf
                    hi_k[s["eq6"]] = [0.0, -EQ6_EPS]
                else:
                    lo_k[s["eq6"]] = -np.inf
                lo_k[s["kinetic_energy"]] = -np.inf
                hi_k[s["kinetic_energy"]] = b.kinetic_energy_max
            lbg_parts.append(lo_k)
            ubg_parts.append(hi_k)
        return np.concatenate(lo), np.concatenate(hi), np.concatenate(lbg_parts), np.concatenate(ubg_parts)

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
    ) -> NLPSolution:
        arrays = self.bounds_arrays(bounds)
        params = np.concatenate([p_target, kappa, [margin]])
        w0 = self.decision_vector(X0, U0, tf0)
        note, iterations = "", 0
        solver = self.solver
        res, stats, solve_s = solve_once(solver, self._stop_check, w0, arrays, params, should_stop, on_iteration)
        stopped = should_stop is not None and should_stop()
        if not stats.get("success", False) and self._fallback is not None and not stopped:
            iterations, note = int(stats.get("iter_count", 0)), f" ({self._fallback_name}, after {stats.get('return_status')} in SQP)"
            solver = self._fallback
            res, stats, more_s = solve_once(solver, self._stop_check, w0, arrays, params, should_stop, on_iteration)
            solve_s += more_s
        self._last_solve_s = solve_s
        self._last_solver = solver
        X, U, tf = self.unpack(res["x"].full().ravel())
        viol = max_violation(res["g"].full().ravel(), arrays[2], arrays[3])
        return NLPSolution(
            X=X, U=U, tf=tf,
            success=bool(stats.get("success", False)), status=str(stats.get("return_status", "unknown")) + note,
            iterations=iterations + int(stats.get("iter_count", -1)), solve_s=solve_s, objective=float(res["f"]), constraint_violation=viol,
        )  # fmt: skip

    def rollout(self, x0: np.ndarray, U: np.ndarray, tf: float, p_target: np.ndarray) -> np.ndarray:
        """The knots' states (nx x (N+1)) of the stage propagated from x0 under the knot
        torques U over tf: a guess whose gap rows all vanish (e.g. a previous plan's torques
        from a new start)."""
        X = np.zeros((self.nx, self.N))
        X[:, 0] = x0
        h = tf / self.intervals
        for k in range(self.intervals):
            X[:, k + 1] = np.asarray(self._stage(X[:, k], U[:, k], U[:, k + 1], h, p_target)[0].full()).ravel()
        return X

    def time_split(self) -> dict[str, float]:
        """Where the last solve's wall time went (``shooting.time_split``; the solver that ran last)."""
        return time_split(self._last_solver, self._last_solve_s)

    def torque(self, U: np.ndarray, tf: float, t: np.ndarray) -> np.ndarray:
        knots = self.tau * tf
        return np.stack([np.interp(t, knots, U[j]) for j in range(U.shape[0])])


def _base_rate(problem: CaptureProblem, x: ca.SX, p_target: ca.SX) -> ca.SX:
    """The base's angular velocity (the rows of v that ``bolza_terminal`` takes) at state x."""
    v = problem.velocity(x, p_target)
    return v[problem.layout.chaser.base_angular_velocity_indices]
