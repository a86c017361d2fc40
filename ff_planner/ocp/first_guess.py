"""First guesses of the OCP's states for step 1 (``ff_planner.planner``).

Both guesses are free-floating motions of the chaser: the base follows from the conserved
momentum h0 (``CaptureProblem.velocity``), integrated with RK4 at steps of at most
``STEP_S``, so only the arm's path differs. The RK4 step is a CasADi function of
``CaptureProblem.dynamics``, built once per problem and mapped over ``MARCH_CHUNK`` steps per call.

  * coasting: zero torque, the chaser turning with its pre-loaded momentum (Eq. 12), the
    arm at rest if it starts so.
  * reaching: the arm moves from phi_0 to a configuration phi_f that puts the tool at the
    grasp point, its approach axis (+y) along the feature's, at t_f, on the smooth profile
        phi(t) = phi_0 + (phi_f - phi_0) sigma(t / t_f),  sigma(s) = 3 s^2 - 2 s^3
    (at rest at both ends). phi_f comes from damped least squares on the grasp frame's
    Jacobian (numeric Pinocchio), with the base at the pose the path itself gives at t_f:
    as the arm moves, the base moves and turns against it (zero linear momentum keeps the
    centre of mass; the angular momentum is not integrable), so phi_f and the path are
    iterated ``REACH_ROUNDS`` times.

The coasting chaser turns with the pre-loaded momentum, by tens of degrees over a guessed
t_f when the target's momentum is large: the arm then starts step 1 pointing away from a
grasp point that it must reach. Measured on vega_nutating_3d (3D chaser, 20 step-1 nodes):
267 step-1 iterations from coasting over the default 7.7 s guess, where the reaching guess
takes fewer (see ``Planner.solve``).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
import pinocchio as pin

from ff_planner.ocp.problem import CaptureProblem

__all__ = ["STEP_S", "REACH_ROUNDS", "coasting_states", "reaching_states", "reach_configuration"]

ArmPath = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""times (T,) -> (phi, dphi), each n_arm x T: a prescribed arm path, rad and rad/s."""

STEP_S = 0.1
"""Largest RK4 step of the guesses, s."""
REACH_ROUNDS = 3
"""Rounds of (path -> base pose at t_f -> phi_f) of the reaching guess."""
IK_ITERATIONS = 60
IK_DAMPING = 0.05
"""Damping lambda of the least-squares steps, (m or rad)."""
IK_BACKOFF = 0.02
"""phi_f is kept this fraction of each joint's range inside its limits."""


def _step_grid(times: np.ndarray, max_step_s: float = STEP_S) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The RK4 steps through ``times`` (from 0): their start times and lengths (at most
    ``max_step_s``, equal within each interval) and, per time after the first, the index of the
    step that ends on it. (``max_step_s`` inf: one step per interval, so that the number of
    steps, and the mapped function ``_marcher`` builds for it, does not depend on t_f.)"""
    starts, lengths, ends = [], [], []
    t = 0.0
    for k in range(1, len(times)):
        n = 1 if not np.isfinite(max_step_s) else max(1, int(np.ceil((times[k] - t) / max_step_s)))
        h = (times[k] - t) / n
        starts += [t + i * h for i in range(n)]
        lengths += [h] * n
        ends.append(len(starts) - 1)
        t = float(times[k])
    return np.array(starts), np.array(lengths), ends


_STEPPERS: dict[int, tuple[CaptureProblem, ca.Function, ca.Function]] = {}


def _steppers(problem: CaptureProblem) -> tuple[ca.Function, ca.Function]:
    """One RK4 step of the guesses as CasADi functions of ``problem.dynamics`` (built once
    per problem, then mapped over ``MARCH_CHUNK`` steps per call):
    base (y, arm_0, arm_mid, arm_end, h, p) -> y+, the base driven by a prescribed arm
    (phi, dphi at the step's start, middle and end); whole (x, h, p) -> x+, zero torque."""
    held = _STEPPERS.get(id(problem))
    if held is not None and held[0] is problem:
        return held[1], held[2]
    layout = problem.layout
    nb, na, nx = layout.n_base_s, layout.nu, layout.nx
    y, x = ca.SX.sym("y", nb), ca.SX.sym("x", nx)
    arms = [ca.SX.sym(f"arm{i}", 2 * na) for i in range(3)]
    h, p = ca.SX.sym("h"), ca.SX.sym("p", problem.n_target)
    u0 = ca.SX.zeros(na)

    def base_rate(yy: ca.SX, arm: ca.SX) -> ca.SX:
        return problem.dynamics(ca.vertcat(yy, arm), u0, p)[:nb]

    k1 = base_rate(y, arms[0])
    k2 = base_rate(y + h / 2 * k1, arms[1])
    k3 = base_rate(y + h / 2 * k2, arms[1])
    k4 = base_rate(y + h * k3, arms[2])
    base = ca.Function("guess_base_step", [y, *arms, h, p], [y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    f = lambda xx: problem.dynamics(xx, u0, p)  # noqa: E731
    j1 = f(x)
    j2 = f(x + h / 2 * j1)
    j3 = f(x + h / 2 * j2)
    j4 = f(x + h * j3)
    whole = ca.Function("guess_whole_step", [x, h, p], [x + h / 6 * (j1 + 2 * j2 + 2 * j3 + j4)])
    _STEPPERS[id(problem)] = (problem, base, whole)
    return base, whole


MARCH_CHUNK = 64
"""RK4 steps per call of a march: ``mapaccum`` unrolls its steps, so building one of n steps
costs O(n) (0.23 s for 1024 steps, 15 ms for 64); a march of any length calls one 64-step
function as often as it needs, the state carried from call to call."""
_MARCHES: dict[tuple[int, str], tuple[CaptureProblem, ca.Function]] = {}


def march_steps(n: int) -> int:
    """The step count a march of n steps runs with: the next multiple of ``MARCH_CHUNK``
    (at least one chunk), the extra steps of zero length."""
    return MARCH_CHUNK * max(1, -(-n // MARCH_CHUNK))


def _marcher(problem: CaptureProblem, which: str) -> ca.Function:
    """The ``which`` ("base" or "whole") RK4 step mapped over ``MARCH_CHUNK`` steps
    (``mapaccum``), built once per problem."""
    key = (id(problem), which)
    held = _MARCHES.get(key)
    if held is not None and held[0] is problem:
        return held[1]
    base, whole = _steppers(problem)
    march = (base if which == "base" else whole).mapaccum(f"guess_{which}_march", MARCH_CHUNK)
    _MARCHES[key] = (problem, march)
    return march


def _run_march(march: ca.Function, y0: np.ndarray, columns: list[np.ndarray], P: np.ndarray) -> np.ndarray:
    """The states after every step (n_y x n) of a march whose per-step inputs are ``columns``
    (each ... x n, n a multiple of ``MARCH_CHUNK``), chunk after chunk."""
    n = columns[0].shape[1]
    out, y = [], np.asarray(y0, dtype=float)
    for c in range(0, n, MARCH_CHUNK):
        Y = np.asarray(march(y, *(col[:, c : c + MARCH_CHUNK] for col in columns), P).full())
        out.append(Y)
        y = Y[:, -1]
    return np.hstack(out)


def _padded(starts: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The step grid padded to ``march_steps`` with zero-length steps at its end (RK4 leaves
    the state unchanged over them)."""
    n = len(starts)
    extra = march_steps(n) - n
    end = starts[-1] + lengths[-1] if n else 0.0
    return np.concatenate([starts, np.full(extra, end)]), np.concatenate([lengths, np.zeros(extra)])


def _march(problem: CaptureProblem, x0: np.ndarray, p: np.ndarray, times: np.ndarray, arm: ArmPath, max_step_s: float = STEP_S) -> np.ndarray:
    """States at ``times`` (from 0) of the base driven by the arm path ``arm``: RK4 on the
    base rows of the dynamics (the first column is x0, which the NLP fixes)."""
    nb = problem.layout.n_base_s
    starts, lengths, ends = _step_grid(times, max_step_s)
    starts, lengths = _padded(starts, lengths)

    def arm_at(ts: np.ndarray) -> np.ndarray:
        return np.vstack(arm(np.asarray(ts, dtype=float)))

    P = np.asarray(p, dtype=float).reshape(-1, 1)  # one column: CasADi repeats it over the steps (a tiled copy took 45 ms to convert)
    columns = [arm_at(starts), arm_at(starts + lengths / 2), arm_at(starts + lengths), lengths.reshape(1, -1)]
    Y = _run_march(_marcher(problem, "base"), x0[:nb], columns, P)
    X = np.zeros((len(x0), len(times)))
    X[:, 0] = x0
    X[:, 1:] = np.vstack([Y[:, ends], arm_at(np.asarray(times[1:], dtype=float))])
    return X


def coasting_states(problem: CaptureProblem, x0: np.ndarray, p: np.ndarray, times: np.ndarray, max_step_s: float = STEP_S) -> np.ndarray:
    """States (nx x len(times)) of the chaser coasting from x0 with zero torque (the whole
    state integrated: an arm moving at t = 0 moves on); RK4 steps of at most ``max_step_s``."""
    starts, lengths, ends = _step_grid(times, max_step_s)
    starts, lengths = _padded(starts, lengths)
    P = np.asarray(p, dtype=float).reshape(-1, 1)  # repeated by CasADi (see _march)
    Y = _run_march(_marcher(problem, "whole"), x0, [lengths.reshape(1, -1)], P)
    X = np.zeros((len(x0), len(times)))
    X[:, 0] = x0
    X[:, 1:] = Y[:, ends]
    return X


def reach_configuration(problem: CaptureProblem, q: np.ndarray, position: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Arm joints (rad) that put the grasp frame of ``problem.chaser`` at ``position`` (m,
    world) with its +y along ``axis`` (world), the base held at q's pose; from q's arm, by
    damped least squares on the frame Jacobian (LOCAL_WORLD_ALIGNED), within the joint
    limits (``IK_BACKOFF`` inside). Best effort: the closest configuration found."""
    ch = problem.chaser
    model, data = ch.model, ch.model.createData()
    fid = ch.grasp_frame_id()
    nqb, nvb = ch.nq_base, ch.nv_base
    planar = problem.layout.planar
    rows = [0, 1, 5] if planar else list(range(6))
    span = ch.q_arm_upper - ch.q_arm_lower
    lo, hi = ch.q_arm_lower + IK_BACKOFF * span, ch.q_arm_upper - IK_BACKOFF * span
    q = np.asarray(q, dtype=float).copy()
    q[nqb:] = np.clip(q[nqb:], lo, hi)
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    best, best_err = q[nqb:].copy(), np.inf
    for _ in range(IK_ITERATIONS):
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        e = np.concatenate([np.asarray(position) - M.translation, np.cross(M.rotation[:, 1], a)])[rows]
        err = float(np.linalg.norm(e))
        if err < best_err:
            best, best_err = q[nqb:].copy(), err
        if err < 1e-6:
            break
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[rows, nvb:]
        step = J.T @ np.linalg.solve(J @ J.T + IK_DAMPING**2 * np.eye(len(rows)), e)
        q[nqb:] = np.clip(q[nqb:] + step, lo, hi)
    return best


def reaching_states(problem: CaptureProblem, x0: np.ndarray, p: np.ndarray, times: np.ndarray, max_step_s: float = STEP_S) -> np.ndarray:
    """States (nx x len(times), times from 0 to t_f = times[-1]) of the chaser whose arm
    moves on the smooth profile to a configuration reaching the grasp feature at t_f (see
    the module text); RK4 steps of at most ``max_step_s`` (inf: one per interval)."""
    layout = problem.layout
    nb, n_arm = layout.n_base_s, layout.nu
    tf = float(times[-1])
    phi0 = np.asarray(x0[nb : nb + n_arm], dtype=float)
    g_pos, _g_vel, g_axis, _w = (np.asarray(v.full()).ravel() for v in problem.target_grasp(tf, tf, p))
    X = coasting_states(problem, x0, p, times, max_step_s)
    phi_f = phi0
    for _ in range(REACH_ROUNDS):
        q_f = np.asarray(problem.configuration(X[:, -1], p).full()).ravel()
        phi_f = reach_configuration(problem, q_f, g_pos, g_axis)
        d = phi_f - phi0

        def arm(t: np.ndarray, d: np.ndarray = d) -> tuple[np.ndarray, np.ndarray]:
            s = np.clip(t / tf, 0.0, 1.0)[None, :]
            return phi0[:, None] + d[:, None] * (3 * s * s - 2 * s**3), d[:, None] * (6 * s - 6 * s * s) / tf

        X = _march(problem, x0, p, times, arm, max_step_s)
    return X
