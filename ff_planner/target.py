"""The target: a rigid body in torque-free motion, and the grasp feature on it.

Frames and units: SI; "world" is the inertial planning frame; quaternions are (x, y, z, w);
the body frame is centred at the target's centre of mass.

Torque-free motion (no external forces or torques, Jankovic & Kirchner assumption 3):
  * the centre of mass moves uniformly, c(t) = c(t_s) + v_c (t - t_s);
  * the angular momentum about the centre of mass, h = R I R^T w, is constant in the world;
  * the body angular velocity w_b = R^T w obeys Euler's equations I dw_b/dt = -w_b x I w_b,
    and dR/dt = R [w_b]x.
The paper's flat spin (w along a principal axis) is the special case of a steady rotation,
R(t) = exp([w]x (t - t_s)) R(t_s) with constant w; general tumbling is integrated
numerically (RK4 on quaternion and body rate, step ``max_step_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

__all__ = ["TargetBody", "TargetState", "TargetMotion", "quat_to_matrix", "matrix_to_quat", "inertia_problem"]


def inertia_problem(inertia: np.ndarray) -> str | None:
    """Why ``inertia`` (3x3, kg m^2) is not a rigid body's inertia, or None if it is one:
    symmetric, positive definite, principal moments obeying the triangle inequality."""
    I = np.asarray(inertia, dtype=float)
    if I.shape != (3, 3):
        return f"must be 3x3, got shape {list(I.shape)}"
    if not np.allclose(I, I.T, atol=1e-9 * max(1.0, float(np.abs(I).max()))):
        return "must be symmetric"
    eig = np.linalg.eigvalsh(I)
    if eig.min() <= 0:
        return f"must be positive definite, eigenvalues {eig.round(6).tolist()}"
    if eig[0] + eig[1] < eig[2] * (1 - 1e-9):
        return f"principal moments {eig.round(6).tolist()} violate the triangle inequality"
    return None


def quat_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(c) for c in q_xyzw)
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    q = pin.Quaternion(np.asarray(R, dtype=float))
    q.normalize()
    return np.array([q.x, q.y, q.z, q.w])


@dataclass(frozen=True)
class TargetBody:
    """Mass properties, shape and grasp feature of the target.

    Attributes:
        mass: kg.
        inertia: 3x3 inertia about the centre of mass, body frame, kg m^2.
        shape: ``"box"`` (``size`` = 3 edge lengths along body x, y, z) or ``"cylinder"``
            (``size`` = (radius, length), axis along body y), m.
        size: see ``shape``.
        grasp_point_body: the grasp point in the body frame, m.
        approach_axis_body: unit vector in the body frame along which the tool approaches
            the grasp point (pointing from the grasp point into the target).
    """

    mass: float
    inertia: np.ndarray
    shape: str
    size: tuple[float, ...]
    grasp_point_body: np.ndarray
    approach_axis_body: np.ndarray


@dataclass(frozen=True)
class TargetState:
    """The target's state at time ``t`` (s, plan time: t = 0 is the manoeuvre start)."""

    t: float
    com_position: np.ndarray
    """Centre of mass, world, m."""
    com_velocity: np.ndarray
    """Centre of mass velocity, world, m/s."""
    orientation: np.ndarray
    """Body orientation, unit quaternion (x, y, z, w), body -> world."""
    angular_velocity: np.ndarray
    """Angular velocity, world frame, rad/s."""


@dataclass(frozen=True)
class TargetMotion:
    """Torque-free motion of a target from a known state.

    Args:
        body: the target's mass properties, shape and grasp feature.
        state: its state at time ``state.t``; states at other times are propagated forward
            or backward from it.
        max_step_s: RK4 step for general tumbling (unused for a steady rotation).
    """

    body: TargetBody
    state: TargetState
    max_step_s: float = 0.01
    _R0: np.ndarray = field(init=False, repr=False)
    _wb0: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        R0 = quat_to_matrix(self.state.orientation)
        object.__setattr__(self, "_R0", R0)
        object.__setattr__(self, "_wb0", R0.T @ np.asarray(self.state.angular_velocity, dtype=float))

    # -- invariants ---------------------------------------------------------------------------
    @property
    def angular_momentum_com(self) -> np.ndarray:
        """h = R I R^T w about the centre of mass, world, N m s (constant)."""
        return self._R0 @ self.body.inertia @ self._wb0

    def angular_momentum(self) -> np.ndarray:
        """L_t about the inertial origin, world, N m s: h + c x m v_c (constant)."""
        c = np.asarray(self.state.com_position, dtype=float)
        p = self.body.mass * np.asarray(self.state.com_velocity, dtype=float)
        return self.angular_momentum_com + np.cross(c, p)

    def kinetic_energy(self) -> float:
        """Rotational plus translational kinetic energy, J (constant)."""
        v = np.asarray(self.state.com_velocity, dtype=float)
        return float(0.5 * self._wb0 @ self.body.inertia @ self._wb0 + 0.5 * self.body.mass * v @ v)

    @property
    def is_steady_rotation(self) -> bool:
        """True if w is along a principal axis (or zero): then w is constant in time."""
        Iw = self.body.inertia @ self._wb0
        n = np.linalg.norm(self._wb0) * np.linalg.norm(Iw)
        return bool(n < 1e-12 or np.linalg.norm(np.cross(self._wb0, Iw)) <= 1e-9 * n)

    # -- state at any time --------------------------------------------------------------------
    def rotation_and_rate(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R(t), w(t)): body -> world rotation and world angular velocity [rad/s]."""
        dt = float(t) - self.state.t
        if self.is_steady_rotation:
            w = self._R0 @ self._wb0
            return pin.exp3(w * dt) @ self._R0, w
        R, wb = self._R0.copy(), self._wb0.copy()
        steps = max(1, math.ceil(abs(dt) / self.max_step_s))
        h = dt / steps
        quat = matrix_to_quat(R)
        for _ in range(steps):
            quat, wb = self._rk4(quat, wb, h)
        R = quat_to_matrix(quat)
        return R, R @ wb

    def _euler_rates(self, quat: np.ndarray, wb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inertia = self.body.inertia
        dwb = np.linalg.solve(inertia, -np.cross(wb, inertia @ wb))
        x, y, z, w = quat
        # dq/dt = 1/2 q (x) (wb, 0), quaternion (x, y, z, w)
        dq = 0.5 * np.array(
            [
                w * wb[0] + y * wb[2] - z * wb[1],
                w * wb[1] + z * wb[0] - x * wb[2],
                w * wb[2] + x * wb[1] - y * wb[0],
                -x * wb[0] - y * wb[1] - z * wb[2],
            ]
        )
        return dq, dwb

    def _rk4(self, quat: np.ndarray, wb: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        k1q, k1w = self._euler_rates(quat, wb)
        k2q, k2w = self._euler_rates(quat + 0.5 * h * k1q, wb + 0.5 * h * k1w)
        k3q, k3w = self._euler_rates(quat + 0.5 * h * k2q, wb + 0.5 * h * k2w)
        k4q, k4w = self._euler_rates(quat + h * k3q, wb + h * k3w)
        quat = quat + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        wb = wb + h / 6 * (k1w + 2 * k2w + 2 * k3w + k4w)
        return quat / np.linalg.norm(quat), wb

    def com_position(self, t: float) -> np.ndarray:
        """Centre of mass at time t, world, m."""
        return np.asarray(self.state.com_position, dtype=float) + np.asarray(
            self.state.com_velocity, dtype=float
        ) * (float(t) - self.state.t)

    def state_at(self, t: float) -> TargetState:
        """The full state at time t."""
        R, w = self.rotation_and_rate(t)
        return TargetState(
            t=float(t),
            com_position=self.com_position(t),
            com_velocity=np.asarray(self.state.com_velocity, dtype=float),
            orientation=matrix_to_quat(R),
            angular_velocity=w,
        )

    # -- the grasp feature --------------------------------------------------------------------
    def grasp(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position [m], velocity [m/s], approach axis) of the grasp feature at t, world."""
        R, w = self.rotation_and_rate(t)
        r = R @ self.body.grasp_point_body
        position = self.com_position(t) + r
        velocity = np.asarray(self.state.com_velocity, dtype=float) + np.cross(w, r)
        return position, velocity, R @ self.body.approach_axis_body
