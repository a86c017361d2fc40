"""One IPOPT call of a built NLP, with a stop check and an iteration observer wired in for its
duration (shared by the transcribed, shooting and stage-wise NLPs)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["StopCheck", "solve_once", "max_violation"]


class StopCheck(ca.Callback):
    """IPOPT iteration callback that asks the solver to stop when ``should_stop()`` is true
    (a time limit passed, or the plan was cancelled), and tells ``on_iteration`` each
    iteration's objective: both set per solve without rebuilding the NLP."""

    def __init__(self, nx: int, ng: int, n_p: int) -> None:
        ca.Callback.__init__(self)
        self._sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "p": n_p, "lam_p": n_p, "f": 1}
        self.should_stop: Callable[[], bool] | None = None
        self.on_iteration: Callable[[float], None] | None = None
        self.construct("stop_check", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:  # noqa: ARG002
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._sizes[ca.nlpsol_out(i)], 1)

    def eval(self, arg: list) -> list:
        if self.on_iteration is not None:
            f = float(arg[ca.nlpsol_out().index("f")])
            try:
                self.on_iteration(f)
            except Exception:  # noqa: BLE001 - an observer must not abort the solve
                self.on_iteration = None
        return [1 if self.should_stop is not None and self.should_stop() else 0]


def solve_once(
    solver: ca.Function,
    stop_check: StopCheck,
    w0: np.ndarray,
    arrays: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    params: np.ndarray,
    should_stop: Callable[[], bool] | None,
    on_iteration: Callable[[float], None] | None,
) -> tuple[dict[str, Any], dict[str, Any], float]:
    """One call of an ``nlpsol`` from w0 (clipped to its bounds ``arrays`` = (lbw, ubw, lbg,
    ubg)) with ``stop_check`` wired to ``should_stop`` / ``on_iteration`` for its duration:
    (result, stats, wall seconds)."""
    lbw, ubw, lbg, ubg = arrays
    stop_check.should_stop = should_stop
    stop_check.on_iteration = on_iteration
    t0 = time.perf_counter()
    try:
        res = solver(x0=np.clip(w0, lbw, ubw), lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg, p=params)
    finally:
        stop_check.should_stop = None
        stop_check.on_iteration = None
    return res, solver.stats(), time.perf_counter() - t0


def max_violation(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> float:
    """The largest amount by which rows g leave [lbg, ubg] (0 if none does)."""
    return float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))
