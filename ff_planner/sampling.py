"""Sampling a solution: the solver's node values through the transcription's own interpolant
(or, for the shooting method, the torques integrated from the start), on a uniform grid,
turned into the quantities a plan carries (numeric Pinocchio).

For each sample time t_k = k t_f / (n - 1): the OCP state x(t_k) and torque u(t_k) from the
interpolant; q(x), v(x) (the base twist from momentum conservation, ``ff_planner.ocp.state``);
the arm accelerations of the free-floating dynamics; the base pose and twist in the world;
the grasp frame's position; the momentum split of Eq. 4-5 (``ff_planner.momentum``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ff_planner.errors import RequestError
from ff_planner.integrate import TorqueProfile
from ff_planner.momentum import momentum_split
from ff_planner.ocp.problem import CaptureProblem
from ff_planner.planner import SolveOutcome
from ff_planner.target import matrix_to_quat
from ff_planner.transcription import get_transcription

__all__ = ["Samples", "sample_solution", "sample_count", "solution_torque", "integrated_states", "MIN_SAMPLES"]

MIN_SAMPLES = 201
"""Fewest samples of a plan (uniform in time, both ends included)."""


def sample_count(tf: float, sample_period_s: float) -> int:
    """Samples of a plan of duration ``tf`` (s): spaced at most ``sample_period_s`` apart and
    at least ``MIN_SAMPLES``."""
    if not (sample_period_s > 0 and math.isfinite(sample_period_s)):
        raise RequestError(f"sample_period_s must be > 0, got {sample_period_s}")
    if not (tf >= 0 and math.isfinite(tf)):
        return MIN_SAMPLES
    return max(MIN_SAMPLES, math.ceil(tf / sample_period_s - 1e-9) + 1)


@dataclass(frozen=True)
class Samples:
    """A solution on a uniform time grid; rows = samples, world frame, SI."""

    t: np.ndarray
    X: np.ndarray
    """OCP states x (nx x n): the last column gives T(t_f)."""
    q_arm: np.ndarray
    v_arm: np.ndarray
    a_arm: np.ndarray
    tau: np.ndarray
    base_position: np.ndarray
    base_orientation: np.ndarray
    """Unit quaternions (x, y, z, w)."""
    base_linear_velocity: np.ndarray
    base_angular_velocity: np.ndarray
    grasp_position: np.ndarray
    L_b: np.ndarray
    L_bm: np.ndarray
    L_p: np.ndarray
    q_final: np.ndarray
    """Pinocchio configuration at t_f."""


def solution_torque(outcome: SolveOutcome) -> TorqueProfile:
    """t [s] -> arm torques [N m] of the final step's own interpolant (also at many times at
    once: ``TorqueProfile.many``)."""
    final = outcome.final
    sol = final.solution
    tr = get_transcription(final.method, final.nodes)

    def many(times: np.ndarray) -> np.ndarray:
        return np.asarray(sol.U @ tr.control_interpolation_matrix(np.asarray(times, dtype=float) / sol.tf).T).T

    return TorqueProfile(many)


INTEGRATION_STEP_S = 0.005
"""Longest RK4 step of ``integrated_states``."""


def integrated_states(
    problem: CaptureProblem, x0: np.ndarray, torque: Callable[[float], np.ndarray], t: np.ndarray, p_target: np.ndarray
) -> np.ndarray:
    """OCP states (nx x len(t)) at the increasing times t (t[0] = 0) of the motion from x0
    under ``torque`` (t [s] -> N m): classical RK4 of ``problem.dynamics`` (the base from the
    conserved momentum, the arm from the ABA), each sample interval cut into steps of at most
    ``INTEGRATION_STEP_S`` (the shooting NLP's own steps are 10-20 times longer: the samples
    are the motion, its knots agree with it to RK4's error at their step)."""
    f = problem.dynamics
    X = np.zeros((len(x0), len(t)))
    X[:, 0] = x = np.asarray(x0, dtype=float)

    def rate(y: np.ndarray, time_s: float) -> np.ndarray:
        return np.asarray(f(y, torque(time_s), p_target).full()).ravel()

    for i in range(1, len(t)):
        n = max(1, math.ceil((t[i] - t[i - 1]) / INTEGRATION_STEP_S - 1e-9))
        h = (t[i] - t[i - 1]) / n
        for j in range(n):
            s0 = t[i - 1] + j * h
            k1 = rate(x, s0)
            k2 = rate(x + h / 2 * k1, s0 + h / 2)
            k3 = rate(x + h / 2 * k2, s0 + h / 2)
            k4 = rate(x + h * k3, s0 + h)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X[:, i] = x
    return X


def sample_solution(problem: CaptureProblem, outcome: SolveOutcome, n_samples: int = MIN_SAMPLES) -> Samples:
    """The final step's solution on ``n_samples`` uniform samples of [0, t_f]."""
    chaser = problem.chaser
    final = outcome.final
    sol = final.solution
    tr = get_transcription(final.method, final.nodes)
    tf = sol.tf
    t = np.linspace(0.0, tf, n_samples)
    p = outcome.p_target
    Us = sol.U @ tr.control_interpolation_matrix(t / tf).T
    if tr.integrates:  # shooting: the states are the torques' motion from x0, not an interpolant
        Xs = integrated_states(problem, sol.X[:, 0], lambda time_s: sol.U @ tr.control_interpolation_matrix(np.array([time_s / tf]))[0], t, p)
    else:
        Xs = sol.X @ tr.interpolation_matrix(t / tf).T
    m, d, work = chaser.model, chaser.model.createData(), chaser.model.createData()
    fid = chaser.grasp_frame_id()
    nb = chaser.nv_base
    keys = ("q", "v", "a", "pos", "quat", "vlin", "vang", "grasp", "L_b", "L_bm", "L_p")
    rows: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    q = np.zeros(m.nq)
    # one call per function over all samples (CasADi maps a function over stacked columns and
    # repeats the one column of the target's parameters: 344 of them tiled over 6400 samples
    # took 0.4 s to convert)
    n = len(t)
    P = np.asarray(p, dtype=float).reshape(-1, 1)
    Q_all = np.asarray(problem.configuration(Xs, P).full()).reshape(m.nq, n)
    V_all = np.asarray(problem.velocity(Xs, P).full()).reshape(m.nv, n)
    tau = np.zeros(m.nv)
    for k in range(n):
        q, v = Q_all[:, k].copy(), V_all[:, k].copy()
        tau[nb:] = Us[:, k]
        a = pin.aba(m, work, q, v, tau)[nb:].copy()  # numeric: the CasADi dynamics mapped over samples cost ~0.15 ms each
        pin.framesForwardKinematics(m, d, q)
        R = d.oMi[1].rotation
        lin, ang = chaser.base_velocity_world(R, v)
        split = momentum_split(chaser, q, v, work)
        rows["q"].append(q[chaser.nq_base :])
        rows["v"].append(v[nb:])
        rows["a"].append(a)
        rows["pos"].append(d.oMi[1].translation.copy())
        rows["quat"].append(matrix_to_quat(R))
        rows["vlin"].append(lin)
        rows["vang"].append(ang)
        rows["grasp"].append(d.oMf[fid].translation.copy())
        rows["L_b"].append(split.L_b)
        rows["L_bm"].append(split.L_bm)
        rows["L_p"].append(split.L_p)
    S = {k: np.array(v) for k, v in rows.items()}
    return Samples(
        t=t,
        X=Xs,
        q_arm=S["q"],
        v_arm=S["v"],
        a_arm=S["a"],
        tau=Us.T,
        base_position=S["pos"],
        base_orientation=S["quat"],
        base_linear_velocity=S["vlin"],
        base_angular_velocity=S["vang"],
        grasp_position=S["grasp"],
        L_b=S["L_b"],
        L_bm=S["L_bm"],
        L_p=S["L_p"],
        q_final=q,
    )
