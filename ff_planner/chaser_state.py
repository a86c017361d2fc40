"""The chaser's measured state, its momentum, and its motion until a plan starts.

A measured state is (q, v) in Pinocchio's conventions (``ff_planner.model.robot``): q the
configuration (base pose, then the arm's joint angles), v the generalized velocity (the base
twist in the base's LOCAL frame, then the joint rates), at a time ``stamp_s`` on the
planner's clock. With no external force, the chaser's momentum h = (P, L) is constant:

    P = m dc/dt,   L = sum_i (I_i w_i + m_i c_i x dc_i/dt)   (world frame, about the inertial origin)

so h = A(q) v with A(q) the momentum map about the origin, from Pinocchio's centroidal map
A_G(q) (about the centre of mass c): A_P = A_G,lin, A_L = A_G,ang + [c]x A_G,lin.

Until the plan starts, the arm follows a known joint motion (held at its measured rates, or
the plan it is executing), and the base moves as momentum conservation dictates: on the rows
the root joint moves in (``Chaser.momentum_rows``), A_b(q) v_b = h - A_m(q) dphi. ``propagate``
integrates that with RK4 on the configuration manifold (``pin.integrate``).

A planar chaser whose arm is at rest (its rates zero and held) is one rigid body: its centre
of mass moves on c(t) = c0 + (P/m) t and it turns at the constant rate w about it, so the
base's origin is at c(t) + R_z(w t) (p0 - c0) and its yaw theta0 + w t. ``propagate`` takes that
exact motion then (the RK4 march of 23 s took 0.3 s of a live plan's answer).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ff_planner.errors import RequestError
from ff_planner.integrate import rk4_step
from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_split

__all__ = [
    "ChaserState",
    "ArmMotion",
    "momentum_map",
    "momentum_of",
    "base_velocity_for",
    "propagate",
    "rewind",
    "held_rates",
    "PROPAGATION_STEP_S",
]

PROPAGATION_STEP_S = 0.01
"""Largest RK4 step of ``propagate``, s."""
UNIT_NORM_TOL = 1e-6
"""How far from 1 the base's rotation parametrisation (quaternion, or (cos, sin)) may be."""

ArmMotion = Callable[[float], tuple[np.ndarray, np.ndarray]]
"""t (s, from the propagation's start) -> (arm joint angles [rad], joint rates [rad/s])."""


@dataclass(frozen=True)
class ChaserState:
    """The chaser's state at ``stamp_s``: Pinocchio q (nq) and v (nv, base twist LOCAL)."""

    stamp_s: float
    q: np.ndarray
    v: np.ndarray

    @classmethod
    def checked(cls, chaser: Chaser, stamp_s: float, q: np.ndarray, v: np.ndarray, where: str = "chaser state") -> ChaserState:
        """A state after checking it fits ``chaser``: sizes, finite values, a unit rotation
        parametrisation. Raises RequestError naming what is wrong."""
        q = np.asarray(q, dtype=float).ravel()
        v = np.asarray(v, dtype=float).ravel()
        m = chaser.model
        if q.shape != (m.nq,) or v.shape != (m.nv,):
            raise RequestError(f"{where}: q must have {m.nq} and v {m.nv} entries, got {q.size} and {v.size}")
        if not (math.isfinite(stamp_s) and np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise RequestError(f"{where}: stamp, q and v must be finite")
        rot = q[2:4] if chaser.planar else q[3:7]
        if abs(float(np.linalg.norm(rot)) - 1.0) > UNIT_NORM_TOL:
            name = "(cos theta, sin theta)" if chaser.planar else "the base quaternion"
            raise RequestError(f"{where}: {name} must have unit norm, got {np.linalg.norm(rot):.9f}")
        return cls(float(stamp_s), q, v)

    def momentum(self, chaser: Chaser) -> np.ndarray:
        """h = (P, L) = A(q) v, world frame, about the inertial origin (N s, N m s)."""
        return momentum_of(chaser, self.q, self.v)


def momentum_map(chaser: Chaser, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """A(q) (6 x nv): (P, L about the inertial origin) = A(q) v (see the module text); its
    product with v is ``momentum_of``. ``data``: a Data of ``chaser.model`` to reuse (one per
    thread; ``propagate`` passes its own to its thousands of calls)."""
    if data is None:
        data = chaser.model.createData()
    Ag = np.array(pin.computeCentroidalMap(chaser.model, data, q))
    com = np.array(data.com[0])
    A = Ag.copy()
    A[3:] += pin.skew(com) @ Ag[:3]
    return A


def momentum_of(chaser: Chaser, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """h = (P, L) = A(q) v (6), N s and N m s: ``ff_planner.momentum.momentum_split``'s P and
    L = L_b + L_bm + L_p."""
    split = momentum_split(chaser, q, np.asarray(v, dtype=float))
    return np.concatenate([split.P, split.L])


def base_velocity_for(chaser: Chaser, q: np.ndarray, v_arm: np.ndarray, h: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """The generalized velocity (nv) whose arm part is ``v_arm`` and whose momentum is ``h``
    on the rows the root moves in: A_b v_b = h - A_m v_arm (``data``: as ``momentum_map``)."""
    A = momentum_map(chaser, q, data)
    nb = chaser.nv_base
    rows = chaser.momentum_rows
    v = np.zeros(chaser.model.nv)
    v[nb:] = v_arm
    v[:nb] = np.linalg.solve(A[np.ix_(rows, range(nb))], (np.asarray(h) - A[:, nb:] @ v_arm)[rows])
    return v


def held_rates(q_arm: np.ndarray, v_arm: np.ndarray) -> ArmMotion:
    """The arm moving on at constant joint rates (its controller holding them)."""
    q_arm, v_arm = np.array(q_arm, dtype=float), np.array(v_arm, dtype=float)
    return lambda t: (q_arm + t * v_arm, v_arm)


def propagate(
    chaser: Chaser, state: ChaserState, duration_s: float, arm: ArmMotion | None = None, max_step_s: float = PROPAGATION_STEP_S
) -> ChaserState:
    """The chaser ``duration_s`` later (stamp included): the arm on ``arm`` (default: its
    measured rates held), the base as momentum conservation moves it (the module text).

    The arm's part of the result is ``arm(duration_s)`` exactly; the base's comes from RK4
    on the manifold with steps of at most ``max_step_s`` (default ``PROPAGATION_STEP_S``; a
    coarser one for screening, ``ff_planner.window``)."""
    if not (math.isfinite(duration_s) and duration_s >= 0):
        raise RequestError(f"propagation time must be finite and >= 0 s, got {duration_s}")
    nqb, nb = chaser.nq_base, chaser.nv_base
    if arm is None and chaser.planar and not np.any(state.v[nb:]):
        return _rigid_planar(chaser, state, duration_s)
    if arm is None:
        arm = held_rates(state.q[nqb:], state.v[nb:])
    h = state.momentum(chaser)
    model = chaser.model
    data = model.createData()  # one for the whole march (createData per call was most of its time)

    def velocity(t: float, q: np.ndarray) -> np.ndarray:
        return base_velocity_for(chaser, q, arm(t)[1], h, data)

    q = state.q.copy()
    if not (math.isfinite(max_step_s) and max_step_s > 0):
        raise RequestError(f"propagation step must be finite and > 0 s, got {max_step_s}")
    steps = max(1, math.ceil(duration_s / max_step_s)) if duration_s > 0 else 0
    dt = duration_s / steps if steps else 0.0
    for k in range(steps):
        q = rk4_step(velocity, k * dt, q, dt, lambda x, dx: pin.integrate(model, x, dx))
    q_arm, v_arm = arm(duration_s)
    q[nqb:] = q_arm
    return ChaserState(state.stamp_s + duration_s, q, base_velocity_for(chaser, q, v_arm, h))


def _rigid_planar(chaser: Chaser, state: ChaserState, duration_s: float) -> ChaserState:
    """``propagate`` of a planar chaser with its arm at rest: the rigid motion of the module
    text. Pinocchio gives the centre of mass and its velocity; the base's twist in its local
    frame, (v_x, v_y, w), follows from the base origin's world velocity v_c + w z x (p - c)."""
    model = chaser.model
    data = model.createData()
    q0, v0 = state.q, state.v
    c0 = pin.centerOfMass(model, data, q0, v0).copy()
    vc = data.vcom[0].copy()
    w = float(v0[2])  # the planar joint's rate about z (local = world for a rotation about z)
    theta = w * duration_s
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    c = c0[:2] + vc[:2] * duration_s
    p = c + rot @ (q0[:2] - c0[:2])
    cos0, sin0 = float(q0[2]), float(q0[3])
    q = q0.copy()
    q[:2] = p
    q[2], q[3] = cos0 * math.cos(theta) - sin0 * math.sin(theta), sin0 * math.cos(theta) + cos0 * math.sin(theta)
    v_origin = vc[:2] + w * np.array([-(p[1] - c[1]), p[0] - c[0]])
    cos1, sin1 = float(q[2]), float(q[3])
    v = v0.copy()
    v[0], v[1] = cos1 * v_origin[0] + sin1 * v_origin[1], -sin1 * v_origin[0] + cos1 * v_origin[1]  # R(theta)^T v
    return ChaserState(state.stamp_s + duration_s, q, v)


def rewind(chaser: Chaser, state: ChaserState, duration_s: float) -> ChaserState:
    """The chaser ``duration_s`` earlier, the arm at its rates held (stamp included): the
    state that ``propagate`` takes to ``state`` in ``duration_s``.

    Free-floating dynamics are reversible: the motion from (q, -v) over a time T is the motion
    into (q, v) run backwards, so the earlier state is propagate((q, -v), T) with its velocity
    negated again. (For a simulated GNC or a test that must publish a chaser arriving at a
    given state; the planner itself never propagates backwards.)"""
    reverse = ChaserState(-state.stamp_s, state.q, -state.v)
    back = propagate(chaser, reverse, duration_s)
    return ChaserState(-back.stamp_s, back.q, -back.v)
