"""The capture OCP by direct multiple shooting: a candidate core of the fast-core study (issue #23).

Decision vector w = (vec X, vec U, t_f): the states x_k at N + 1 knots t_k = k t_f / N and the
joint torques u_k at the same knots. Between two knots the torque is *linear*,
u(t) = u_k + (u_{k+1} - u_k) (t - t_k) / h (h = t_f / N), and the chaser's free-floating
dynamics (``CaptureProblem.dynamics``: the base from the conserved momentum, the arm from the
ABA) are integrated by ``substeps`` classical RK4 steps of h / substeps, so that the motion a
solution stands for is exactly what an RK4 replay of its piecewise-linear torques at that step
gives (a replay at a finer step differs only by RK4's own error). Rows:

* gaps: x_{k+1} - Phi(x_k, u_k, u_{k+1}, h), k = 0 .. N-1 (Phi: the RK4 steps);
* at t_f, as in ``ff_planner.ocp.nlp``: the grasp equality and alignment (and the full
  grasp rows in 3D), Eq. 6, the kinetic-energy bound;
* clearances at the knots 1 .. N (one row per pair, or their smooth minimum);
* limits: joint angles and rates at the knots, torques at the knots (a linear torque stays
  within them between the knots), t_f; x_0 fixed.

Objectives, both quadratic in (X, U) for a given t_f:

* ``min_torque`` (Eq. 8): int |u|^2 dt, exact for the linear pieces:
  sum_k h (|u_k|^2 + u_k . u_{k+1} + |u_{k+1}|^2) / 3;
* ``bolza`` (Eq. 9): the Mayer term kappa_1 |w_b(t_f)| (``CaptureProblem.bolza_terminal``) +
  int kappa_2 |dphi|^2 + kappa_3 |u|^2 dt (the rates by the trapezoidal rule on the knots, the
  torques exactly).

Hessian of the Lagrangian given to IPOPT (``hessian``): ``exact`` (all second derivatives,
those of the RK4 gaps through the ABA included) or ``objective`` (lam_f grad^2 f only: the
constraints' curvature left out, a constrained Gauss-Newton step). With ``objective`` no
second derivative of the dynamics is ever formed; IPOPT's stopping test is unchanged, so a
converged solve is a KKT point of the same NLP.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Literal, get_args

import casadi as ca
import numpy as np

from ff_planner.errors import RequestError
from ff_planner.ocp.bounds import NLPBounds, decision_bounds, row_bounds
from ff_planner.ocp.nlp import NLPSolution, Objective
from ff_planner.ocp.problem import CaptureProblem
from ff_planner.ocp.solver_calls import StopCheck as _StopCheck
from ff_planner.ocp.solver_calls import max_violation, solve_once

__all__ = ["ShootingNLP", "ShootingHessian", "SHOOTING_HESSIANS", "rk4_stage"]

ShootingHessian = Literal["exact", "objective"]
SHOOTING_HESSIANS: tuple[str, ...] = get_args(ShootingHessian)


def rk4_stage(problem: CaptureProblem, substeps: int, inner_rates: bool = False) -> ca.Function:
    """Phi(x, u0, u1, h, p) -> x+: ``substeps`` RK4 steps of h / substeps of
    ``problem.dynamics`` with the torque linear from u0 (t = 0) to u1 (t = h).

    ``inner_rates``: a second output, the arm's joint rates after each RK4 step but the last
    (nu x (substeps - 1), column m after m + 1 steps): the points between the knots where the
    rate limits must also hold (a rate arc at its limit bulges between knots 0.36 s apart by
    6 % on the paper's S/C wrist)."""
    layout = problem.layout
    x = ca.SX.sym("x", layout.nx)
    u0, u1 = ca.SX.sym("u0", layout.nu), ca.SX.sym("u1", layout.nu)
    h, p = ca.SX.sym("h"), ca.SX.sym("p", problem.n_target)
    y = x
    step = h / substeps
    inner = []
    for m in range(substeps):
        ua = u0 + (u1 - u0) * (m / substeps)
        ub = u0 + (u1 - u0) * ((m + 0.5) / substeps)
        uc = u0 + (u1 - u0) * ((m + 1) / substeps)
        k1 = problem.dynamics(y, ua, p)
        k2 = problem.dynamics(y + step / 2 * k1, ub, p)
        k3 = problem.dynamics(y + step / 2 * k2, ub, p)
        k4 = problem.dynamics(y + step * k3, uc, p)
        y = y + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if m < substeps - 1:
            inner.append(y[layout.arm_v])
    if not inner_rates:
        return ca.Function("rk4_stage", [x, u0, u1, h, p], [y], ["x", "u0", "u1", "h", "p"], ["x_next"])
    rates = ca.horzcat(*inner) if inner else ca.SX(layout.nu, 0)
    return ca.Function("rk4_stage", [x, u0, u1, h, p], [y, rates], ["x", "u0", "u1", "h", "p"], ["x_next", "inner_rates"])


class ShootingNLP:
    """The capture OCP by multiple shooting (module text), one objective, solved by IPOPT.

    ``solve`` has the signature of ``ff_planner.ocp.nlp.TranscribedNLP.solve`` (X0: nx x (N+1),
    U0: nu x (N+1)) and returns an ``NLPSolution`` whose X and U are at the N + 1 knots."""

    def __init__(
        self,
        problem: CaptureProblem,
        objective: Objective,
        *,
        intervals: int = 20,
        substeps: int = 2,
        hessian: str = "objective",
        clearance_rows: str = "pairs",
        tol: float = 1e-6,
        max_iter: int = 1500,
        verbose: bool = False,
    ) -> None:
        if objective not in ("min_torque", "bolza"):
            raise RequestError(f"objective must be min_torque or bolza, got {objective!r}")
        if hessian not in SHOOTING_HESSIANS:
            raise RequestError(f"hessian must be one of {list(SHOOTING_HESSIANS)}, got {hessian!r}")
        if clearance_rows not in ("pairs", "smooth_min"):
            raise RequestError(f"clearance_rows must be pairs or smooth_min, got {clearance_rows!r}")
        if intervals < 2 or substeps < 1:
            raise RequestError(f"intervals must be >= 2 and substeps >= 1, got {intervals} and {substeps}")
        t0 = time.perf_counter()
        self.problem, self.objective = problem, objective
        self.intervals, self.substeps, self.hessian = intervals, substeps, hessian
        layout = problem.layout
        N, nx, nu = intervals, layout.nx, layout.nu
        self.nx, self.nu, self.N = nx, nu, N + 1
        self.tau = np.linspace(0.0, 1.0, N + 1)
        """The knots' times over t_f."""
        X, U, tf = ca.MX.sym("X", nx, N + 1), ca.MX.sym("U", nu, N + 1), ca.MX.sym("tf")
        p_target, kappa, margin = ca.MX.sym("p_target", problem.n_target), ca.MX.sym("kappa", 3), ca.MX.sym("margin")
        h = tf / N
        self.stage = rk4_stage(problem, substeps)
        nxt = self.stage.map(N)(X[:, :-1], U[:, :-1], U[:, 1:], ca.repmat(h, 1, N), ca.repmat(p_target, 1, N))
        gaps = ca.vec(X[:, 1:] - nxt)
        xf = X[:, -1]
        u_a, u_b = U[:, :-1], U[:, 1:]
        torque = h * ca.sum2(ca.sum1(u_a * u_a + u_a * u_b + u_b * u_b)) / 3
        if objective == "min_torque":
            J = torque
        else:
            rates = X[layout.arm_v, :]
            trapezoid = np.ones(N + 1)
            trapezoid[[0, -1]] = 0.5
            J = problem.bolza_terminal(xf, p_target, kappa) + kappa[1] * h * ca.mtimes(ca.sum1(rates * rates), ca.DM(trapezoid)) + kappa[2] * torque
        times = ca.DM(self.tau[1:]).T * tf
        clearance = problem.clearance if clearance_rows == "pairs" else problem.clearance_min
        clear = clearance.map(N)(X[:, 1:], times, ca.repmat(tf, 1, N), ca.repmat(p_target, 1, N), ca.repmat(margin, 1, N))
        blocks = [
            ("gaps", gaps),
            ("grasp", problem.grasp_equality(xf, tf, p_target)),
            ("alignment", problem.grasp_alignment(xf, tf, p_target)),
            ("grasp_full", problem.grasp_full(xf, tf, p_target)),
            ("full_alignment", problem.grasp_full_alignment(xf, tf, p_target)),
            ("eq6", problem.eq6(xf, p_target)),
            ("kinetic_energy", problem.kinetic_energy(xf, p_target)),
            ("clearance", ca.vec(clear)),
        ]
        self._slices: dict[str, slice] = {}
        start = 0
        for name, expr in blocks:
            self._slices[name] = slice(start, start + expr.numel())
            start += expr.numel()
        self.ng = start
        g = ca.vertcat(*(e for _, e in blocks))
        w = ca.vertcat(ca.vec(X), ca.vec(U), tf)
        params = ca.vertcat(p_target, kappa, margin)
        self._stop_check = _StopCheck(w.numel(), self.ng, params.numel())
        nlp = ca.Function("nlp", [w, params], [J, g], ["x", "p"], ["f", "g"]).expand()
        opts: dict[str, Any] = {
            "iteration_callback": self._stop_check,
            "print_time": False,
            "ipopt.print_level": 5 if verbose else 0,
            "ipopt.sb": "yes",
            "ipopt.tol": tol,
            "ipopt.acceptable_tol": max(10 * tol, 1e-4),
            "ipopt.constr_viol_tol": tol,
            "ipopt.max_iter": max_iter,
            "ipopt.linear_solver": "mumps",
            "ipopt.mu_strategy": "adaptive",
            "calc_lam_p": False,
            "no_nlp_grad": True,
        }
        if hessian == "objective":
            ws, ps = ca.SX.sym("w", w.numel()), ca.SX.sym("p", params.numel())
            lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", self.ng)
            f_s, _g_s = nlp(ws, ps)
            H = ca.triu(ca.hessian(lam_f * f_s, ws)[0])
            opts["hess_lag"] = ca.Function("hess_lag", [ws, ps, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        self.solver = ca.nlpsol(f"capture_shooting_{N}x{substeps}_{objective}_{hessian}", "ipopt", nlp, opts)
        self.build_s = time.perf_counter() - t0
        self._last_solve_s = 0.0

    def decision_vector(self, X: np.ndarray, U: np.ndarray, tf: float) -> np.ndarray:
        return np.concatenate([np.asarray(X).ravel(order="F"), np.asarray(U).ravel(order="F"), [tf]])

    def bounds_arrays(self, b: NLPBounds) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbw, ubw, lbg, ubg) of one solve (``ff_planner.ocp.bounds``)."""
        return (*decision_bounds(b, self.N), *row_bounds(b, self.ng, self._slices))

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
        """Solve from the guess (X0, U0 at the knots, tf0); as ``TranscribedNLP.solve``."""
        arrays = self.bounds_arrays(bounds)
        params = np.concatenate([p_target, kappa, [margin]])
        w0 = self.decision_vector(X0, U0, tf0)
        res, stats, solve_s = solve_once(self.solver, self._stop_check, w0, arrays, params, should_stop, on_iteration)
        self._last_solve_s = solve_s
        w = res["x"].full().ravel()
        nX = self.nx * self.N
        return NLPSolution(
            X=w[:nX].reshape((self.nx, self.N), order="F"),
            U=w[nX : nX + self.nu * self.N].reshape((self.nu, self.N), order="F"),
            tf=float(w[-1]),
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "unknown")),
            iterations=int(stats.get("iter_count", -1)),
            solve_s=solve_s,
            objective=float(res["f"]),
            constraint_violation=max_violation(res["g"].full().ravel(), arrays[2], arrays[3]),
        )

    def time_split(self) -> dict[str, float]:
        """Where the last solve's wall time went, s: IPOPT's calls of each NLP function
        (``nlp_f``, ``nlp_g``, ``nlp_grad_f``, ``nlp_jac_g``, ``nlp_hess_l``) and the rest
        (``ipopt``: its linear algebra and bookkeeping)."""
        return time_split(self.solver, self._last_solve_s)

    def torque(self, U: np.ndarray, tf: float, t: np.ndarray) -> np.ndarray:
        """The piecewise-linear torque of knots U (nu x (N+1)) at times t (0 .. tf), N m."""
        knots = self.tau * tf
        return np.stack([np.interp(t, knots, U[j]) for j in range(U.shape[0])])


def time_split(solver: ca.Function, total_s: float) -> dict[str, float]:
    """Where an ``nlpsol``'s last solve of ``total_s`` wall seconds went (see
    ``ShootingNLP.time_split``; the iteration callback is ``callback_fun``), s."""
    stats = solver.stats()
    parts = {k[len("t_wall_") :]: float(v) for k, v in stats.items() if k.startswith("t_wall_")}
    parts["ipopt"] = max(0.0, total_s - sum(parts.values()))
    return parts
