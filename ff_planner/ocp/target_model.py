"""The target's torque-free motion as NLP parameters: closed form where there is one, a
Chebyshev fit of the propagated motion where there is not. Built once, the same symbolic
form serves every target, so no request rebuilds the NLP.

Every motion is written, with dt = t - t_ref (t_ref = 0, or t_f for a state given at
contact), as

    R(dt) = Rot(a1, r1 dt) R_ref Rot(a2, r2 dt) C(dt)                (body -> world)
    w(dt) = r1 a1 + Rot(a1, r1 dt) R_ref (r2 a2) + W(dt)             (world, rad/s)

where Rot(a, theta) is Rodrigues' rotation about the unit axis a (a2 in the body frame),
and C (3x3) and W (3) are Chebyshev series sum_k c_k T_k(x) in x = 2 (dt - lo) / (hi - lo) - 1
over the window [lo, hi] (s) of dt the plan can reach:

  * steady rotation (w along a principal axis, or a spherical body): a1 = w / |w|,
    r1 = |w|, r2 = 0, C = I, W = 0. Exact.
  * axisymmetric body (two equal principal moments I_t, the third I_3 about the body axis
    a2): torque-free motion is the spin about a2 at r2 = (I_t - I_3) / I_t (w_b . a2) in the
    body plus the coning of a2 about h at r1 = |h| / I_t, a1 = h / |h|: then
    w = h / I_t + r2 R a2, which is what I w_b = h gives for such a body. C = I, W = 0. Exact.
  * triaxial body: a1 = h / |h| and r1 = 2 T / |h| (w . h = 2 T is constant), r2 = 0; C and
    W interpolate (Rot(a1, r1 dt) R_ref)^T R(dt) and w(dt) - r1 a1 at ``CHEBYSHEV_TERMS``
    Chebyshev points of the window, from the motion propagated by ``TargetMotion``
    (Runge-Kutta-Munthe-Kaas on SO(3)). Removing the mean rotation about h leaves smooth
    residuals that a few dozen terms fit; the fit is checked on a finer grid and refused
    (RequestError) if it moves the target's farthest point (grasp point or shape corner) by
    more than ``FIT_TOLERANCE_M`` or changes its velocity by more than ``FIT_TOLERANCE_MPS``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import casadi as ca
import numpy as np

from ff_planner.errors import RequestError
from ff_planner.target import TargetMotion, quat_to_matrix

__all__ = [
    "CHEBYSHEV_TERMS",
    "FIT_TOLERANCE_M",
    "FIT_TOLERANCE_MPS",
    "MotionForm",
    "MotionParameters",
    "motion_function",
    "rotation_about",
]

CHEBYSHEV_TERMS = 24
"""Terms of the Chebyshev series of C and W (degree 23)."""
FIT_TOLERANCE_M = 1e-5
"""Largest displacement of the target's farthest point that the fit may cause, m (0.01 mm:
ten times under issue #12's 0.1 mm)."""
FIT_TOLERANCE_MPS = 1e-5
"""Largest velocity error of that point that the fit may cause, m/s."""
FIT_STEP_RAD = 0.005
"""Rotation per step of the propagation the fit interpolates, rad."""
AXISYMMETRY_RTOL = 1e-9
"""Two principal moments closer than this (relative) make a body axisymmetric."""

MotionForm = Literal["steady", "axisymmetric", "fitted"]


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: the rotation by ``angle`` (rad) about the unit ``axis``."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _rotation_sym(axis: ca.SX, angle: ca.SX) -> ca.SX:
    K = ca.vertcat(
        ca.horzcat(0, -axis[2], axis[1]),
        ca.horzcat(axis[2], 0, -axis[0]),
        ca.horzcat(-axis[1], axis[0], 0),
    )
    return ca.SX.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def _chebyshev_basis(x: ca.SX | float, n: int) -> list:
    """T_0(x) ... T_{n-1}(x) by the three-term recurrence."""
    T = [1.0 + 0.0 * x, x]
    while len(T) < n:
        T.append(2 * x * T[-1] - T[-2])
    return T[:n]


@dataclass(frozen=True)
class MotionParameters:
    """The numbers of one target motion in the form of the module text.

    Attributes:
        form: which of the three cases made them.
        R_ref: body -> world rotation at dt = 0.
        a1, r1: world axis and rate (rad/s) of the outer rotation.
        a2, r2: body axis and rate (rad/s) of the inner rotation.
        window: (lo, hi), s: the dt the series are fitted over (any for the closed forms).
        C: 9 x CHEBYSHEV_TERMS coefficients of C (column-major 3x3 per term).
        W: 3 x CHEBYSHEV_TERMS coefficients of W.
        fit_error_m: the fit's largest displacement of the farthest point on the check grid
            (0 for the closed forms).
    """

    form: MotionForm
    R_ref: np.ndarray
    a1: np.ndarray
    r1: float
    a2: np.ndarray
    r2: float
    window: tuple[float, float]
    C: np.ndarray
    W: np.ndarray
    fit_error_m: float = 0.0

    SIZE = 9 + 3 + 1 + 3 + 1 + 2 + 12 * CHEBYSHEV_TERMS

    def pack(self) -> np.ndarray:
        return np.concatenate(
            [
                np.asarray(self.R_ref).reshape(-1, order="F"),
                self.a1,
                [self.r1],
                self.a2,
                [self.r2],
                self.window,
                self.C.reshape(-1, order="F"),
                self.W.reshape(-1, order="F"),
            ]
        )

    @classmethod
    def of(cls, motion: TargetMotion, window: tuple[float, float]) -> MotionParameters:
        """The parameters of ``motion`` from its reference state (dt = t - motion.state.t),
        valid for dt in ``window`` (s). Raises RequestError if a fit is needed and misses
        ``FIT_TOLERANCE_M``."""
        lo, hi = float(window[0]), float(window[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise RequestError(f"the target motion's window must be finite with hi > lo, got [{lo}, {hi}] s")
        R_ref = quat_to_matrix(motion.state.orientation)
        eye = np.zeros((9, CHEBYSHEV_TERMS))
        eye[:, 0] = np.eye(3).reshape(-1, order="F")
        zero_w = np.zeros((3, CHEBYSHEV_TERMS))
        w = np.asarray(motion.state.angular_velocity, dtype=float)
        rate = float(np.linalg.norm(w))
        z = np.zeros(3)
        if motion.is_steady_rotation:
            axis = w / rate if rate > 0 else np.array([0.0, 0.0, 1.0])
            return cls("steady", R_ref, axis, rate, z, 0.0, (lo, hi), eye, zero_w)
        inertia = np.asarray(motion.body.inertia, dtype=float)
        moments, axes = np.linalg.eigh(inertia)
        h = motion.angular_momentum_com
        hn = float(np.linalg.norm(h))
        a1 = h / hn
        scale = float(moments.max())
        w_b = R_ref.T @ w
        for k_sym, (i, j) in ((0, (1, 2)), (2, (0, 1))):
            if abs(moments[i] - moments[j]) <= AXISYMMETRY_RTOL * scale:
                I_t, I_3 = float(moments[i]), float(moments[k_sym])
                a2 = axes[:, k_sym]
                r2 = (I_t - I_3) / I_t * float(w_b @ a2)
                return cls("axisymmetric", R_ref, a1, hn / I_t, a2, r2, (lo, hi), eye, zero_w)
        r1 = 2.0 * motion.kinetic_energy_rotational() / hn
        return cls._fitted(motion, R_ref, a1, r1, (lo, hi))

    @classmethod
    def _fitted(cls, motion: TargetMotion, R_ref: np.ndarray, a1: np.ndarray, r1: float, window: tuple[float, float]) -> MotionParameters:
        lo, hi = window
        n = CHEBYSHEV_TERMS
        x_nodes = np.cos(np.pi * (np.arange(n) + 0.5) / n)  # Chebyshev points of the first kind
        x_check = np.linspace(-1.0, 1.0, 8 * n + 1)

        def dt_of(x: np.ndarray) -> np.ndarray:
            return lo + 0.5 * (x + 1.0) * (hi - lo)

        t0 = motion.state.t
        dts = np.concatenate([dt_of(x_nodes), dt_of(x_check)])
        # RK4 steps of at most FIT_STEP_RAD of rotation (and max_step_s): a global error
        # ~ (w h)^4 w T, below 1e-8 rad over minutes
        rate = float(np.linalg.norm(motion.state.angular_velocity))
        step = min(max(motion.max_step_s, 0.05), FIT_STEP_RAD / max(rate, 1e-9))
        Rs, ws = dataclasses.replace(motion, max_step_s=step).rotations_and_rates(t0 + dts)
        c_vals = np.empty((len(dts), 9))
        w_vals = np.empty((len(dts), 3))
        for k, dt in enumerate(dts):
            outer = rotation_about(a1, r1 * dt) @ R_ref
            c_vals[k] = (outer.T @ Rs[k]).reshape(-1, order="F")
            w_vals[k] = ws[k] - r1 * a1
        C = np.polynomial.chebyshev.chebfit(x_nodes, c_vals[:n], n - 1).T
        W = np.polynomial.chebyshev.chebfit(x_nodes, w_vals[:n], n - 1).T
        params = cls("fitted", R_ref, a1, r1, np.zeros(3), 0.0, (lo, hi), C, W)
        lever = motion.body.reach_radius
        pos, vel = 0.0, 0.0
        for k in range(n, len(dts)):
            R_fit, w_fit = params.evaluate(float(dts[k]))
            pos = max(pos, lever * float(np.linalg.norm(R_fit - Rs[k], 2)))
            vel = max(vel, lever * float(np.linalg.norm(w_fit - ws[k])))
        if pos > FIT_TOLERANCE_M or vel > FIT_TOLERANCE_MPS:
            raise RequestError(
                f"the target's tumbling over dt in [{lo:g}, {hi:g}] s is not fitted by {n} Chebyshev terms within "
                f"{1000 * FIT_TOLERANCE_M:g} mm and {1000 * FIT_TOLERANCE_MPS:g} mm/s (the fit is off by {1000 * pos:.3g} mm "
                f"and {1000 * vel:.3g} mm/s at its farthest point, {lever:.2f} m from the centre of mass); "
                "a shorter tf_max_s makes the window shorter"
            )
        worst = pos
        return cls("fitted", R_ref, a1, r1, np.zeros(3), 0.0, (lo, hi), C, W, fit_error_m=worst)

    def evaluate(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(R, w) at dt, numerically, by the same function the NLP uses."""
        R, w = motion_function()(self.pack(), dt)
        return np.asarray(R.full()), np.asarray(w.full()).ravel()


def motion_symbolic(p: ca.SX, dt: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(R(dt), w(dt)) of the module text from the packed ``MotionParameters`` p."""
    R_ref = ca.reshape(p[0:9], 3, 3)
    a1, r1, a2, r2 = p[9:12], p[12], p[13:16], p[16]
    lo, hi = p[17], p[18]
    n = CHEBYSHEV_TERMS
    C_coef = ca.reshape(p[19 : 19 + 9 * n], 9, n)
    W_coef = ca.reshape(p[19 + 9 * n : 19 + 12 * n], 3, n)
    x = 2 * (dt - lo) / (hi - lo) - 1
    basis = ca.vertcat(*_chebyshev_basis(x, n))
    C = ca.reshape(C_coef @ basis, 3, 3)
    outer = _rotation_sym(a1, r1 * dt) @ R_ref
    R = outer @ _rotation_sym(a2, r2 * dt) @ C
    w = r1 * a1 + outer @ (r2 * a2) + W_coef @ basis
    return R, w


@lru_cache(maxsize=1)
def motion_function() -> ca.Function:
    """``(p, dt) -> (R, w)``: ``motion_symbolic`` as a CasADi function."""
    p = ca.SX.sym("p", MotionParameters.SIZE)
    dt = ca.SX.sym("dt")
    R, w = motion_symbolic(p, dt)
    return ca.Function("target_motion", [p, dt], [R, w], ["p", "dt"], ["R", "w"])
