"""The target: a rigid body in torque-free motion, and the grasp feature on it.

Frames and units: SI; "world" is the inertial planning frame; quaternions are (x, y, z, w);
the body frame is centred at the target's centre of mass.

Torque-free motion (no external forces or torques, Jankovic & Kirchner assumption 3):
  * the centre of mass moves uniformly, c(t) = c(t_s) + v_c (t - t_s);
  * the angular momentum about the centre of mass, h = R I R^T w, is constant in the world;
  * the body angular velocity w_b = R^T w obeys Euler's equations I dw_b/dt = -w_b x I w_b,
    and dR/dt = R [w_b]x.
The paper's flat spin (w along a principal axis) is the special case of a steady rotation,
R(t) = exp([w]x (t - t_s)) R(t_s) with constant w. General tumbling is integrated on SO(3)
(Runge-Kutta-Munthe-Kaas): each step of length h writes R(t) = R_k exp([u(t)]x) and
integrates the vector ODE

    du/dt = J_r(u)^-1 w_b,    I dw_b/dt = -w_b x I w_b,    u(t_k) = 0

with ``ff_planner.integrate.rk4_step`` (J_r^-1 is ``pin.Jlog3(exp3(u))``), then sets
R_{k+1} = R_k ``pin.exp3``(u(t_k + h)): R stays a rotation to machine precision and the
scheme is fourth order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import coal
import numpy as np
import pinocchio as pin

from ff_planner.integrate import rk4_step

__all__ = [
    "TargetBody",
    "TargetShape",
    "GraspMatch",
    "GRASP_MATCHES",
    "TargetState",
    "TargetMotion",
    "quat_to_matrix",
    "matrix_to_quat",
    "inertia_problem",
    "perpendicular_pair",
]

TargetShape = Literal["box", "cylinder"]
GraspMatch = Literal["axis", "full"]
"""How the grasp frame must meet the feature at contact: ``axis`` (an axisymmetric feature,
e.g. a nozzle: the approach axis and the angular rate across it; roll free) or ``full``
(the whole orientation and angular velocity: SE(3), for a feature that is not axisymmetric)."""
GRASP_MATCHES: tuple[str, ...] = ("axis", "full")

_CYLINDER_Z_TO_BODY_Y = pin.utils.rpyToMatrix(-math.pi / 2, 0.0, 0.0)
"""Rotation from a z-axis cylinder's frame (coal, RViz) to the target's body y-axis cylinder."""


MAX_INERTIA_KG_M2 = 1e12
"""Larger inertia components are refused as implausible (the ISS's are about 1e8 kg m^2)."""


def inertia_problem(inertia: np.ndarray) -> str | None:
    """Why ``inertia`` (3x3, kg m^2) is not a rigid body's inertia, or None if it is one:
    symmetric, positive definite, principal moments obeying the triangle inequality."""
    I = np.asarray(inertia, dtype=float)  # noqa: E741 - the inertia's usual name
    if I.shape != (3, 3):
        return f"must be 3x3, got shape {list(I.shape)}"
    if not np.all(np.isfinite(I)):
        return "must be finite"
    if np.abs(I).max() > MAX_INERTIA_KG_M2:
        return f"has a component beyond {MAX_INERTIA_KG_M2:g} kg m^2 (largest {np.abs(I).max():.3g})"
    if not np.allclose(I, I.T, atol=1e-9 * max(1.0, float(np.abs(I).max()))):
        return "must be symmetric"
    eig = np.linalg.eigvalsh(I)
    if eig.min() <= 0:
        return f"must be positive definite, eigenvalues {eig.round(6).tolist()}"
    if eig[0] + eig[1] < eig[2] * (1 - 1e-9):
        return f"principal moments {eig.round(6).tolist()} violate the triangle inequality"
    return None


def perpendicular_pair(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to the unit vector a and to each other; e2 = z when a
    is in the x-y plane (the planar NLP's rows use e1, in the plane)."""
    z = np.array([0.0, 0.0, 1.0])
    if abs(a @ z) < 1e-9:
        e1 = np.cross(z, a)
        return e1 / np.linalg.norm(e1), z
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def quat_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(c) for c in q_xyzw)
    return np.asarray(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    q = pin.Quaternion(np.asarray(R, dtype=float))
    q.normalize()
    return np.array([q.x, q.y, q.z, q.w])


DEFAULT_FEATURE_RADIUS_M = 0.05
"""Radius of the grasp feature (nozzle) when a scenario or message does not give one, m."""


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
        feature_radius: radius of the grasp feature (the nozzle), m: a cylinder of this radius
            from the grasp point along the approach axis into the body (``feature_segment``),
            which every chaser body but the one holding the grasp frame must keep clear of;
            0 leaves the feature out.
        grasp_match: ``GraspMatch``.
        grasp_x_axis_body: for ``full``: the unit vector, body frame, perpendicular to the
            approach axis, along which the grasp frame's +x must lie at contact (the tool
            approaches along its +y); unused for ``axis``.
    """

    mass: float
    inertia: np.ndarray
    shape: TargetShape
    size: tuple[float, ...]
    grasp_point_body: np.ndarray
    approach_axis_body: np.ndarray
    feature_radius: float = DEFAULT_FEATURE_RADIUS_M
    grasp_match: GraspMatch = "axis"
    grasp_x_axis_body: np.ndarray | None = None

    def grasp_frame_problem(self) -> str | None:
        """Why ``grasp_match`` and ``grasp_x_axis_body`` do not make a grasp frame, or None."""
        if self.grasp_match not in GRASP_MATCHES:
            return f"grasp_match must be one of {list(GRASP_MATCHES)}, got {self.grasp_match!r}"
        if self.grasp_match == "axis":
            return None
        if self.grasp_x_axis_body is None:
            return "grasp_match 'full' needs grasp_x_axis_body (the tool's +x at contact, body frame)"
        x = np.asarray(self.grasp_x_axis_body, dtype=float)
        a = np.asarray(self.approach_axis_body, dtype=float)
        if x.shape != (3,) or not np.all(np.isfinite(x)) or np.max(np.abs(x)) < 1e-9:
            return "grasp_x_axis_body must be a finite non-zero 3-vector"
        x, a = x / np.max(np.abs(x)), a / np.max(np.abs(a))  # scaled: a huge vector's norm overflows
        tilt = float(abs(float(x @ a)) / (np.linalg.norm(x) * np.linalg.norm(a)))
        if tilt > math.sin(math.radians(0.5)):
            return f"grasp_x_axis_body must be perpendicular to approach_axis_body (it is {math.degrees(math.asin(min(1.0, tilt))):.2f} deg off)"
        return None

    def grasp_rotation_body(self) -> np.ndarray:
        """The grasp frame's orientation at contact in the body frame (columns x, y = approach
        axis, z = x cross y), for ``full``; x is made exactly perpendicular to y."""
        a = np.asarray(self.approach_axis_body, dtype=float)
        a = a / np.linalg.norm(a)
        x = np.asarray(self.grasp_x_axis_body if self.grasp_x_axis_body is not None else perpendicular_pair(a)[0], dtype=float)
        x = x / np.max(np.abs(x))  # scaled first: the norm of a huge (finite) vector overflows
        x = x - (x @ a) * a
        x = x / np.linalg.norm(x)
        return np.column_stack([x, a, np.cross(x, a)])

    # -- the shape, for collisions and drawing ------------------------------------------------
    @property
    def is_cylinder(self) -> bool:
        return self.shape == "cylinder"

    @property
    def semi_axes(self) -> np.ndarray:
        """Half-extents along body x, y, z, m: box edges / 2, or (r, length / 2, r)."""
        if self.is_cylinder:
            r, length = self.size
            return np.array([r, 0.5 * length, r])
        return 0.5 * np.asarray(self.size, dtype=float)

    @property
    def shape_extents(self) -> np.ndarray:
        """Full extents of the shape in its own frame (``shape_rotation``), m: the box edges,
        or (2 r, 2 r, length) for the cylinder, whose own axis is z (coal, RViz markers)."""
        if self.is_cylinder:
            r, length = self.size
            return np.array([2 * r, 2 * r, length])
        return np.asarray(self.size, dtype=float)

    @property
    def shape_rotation(self) -> np.ndarray:
        """Rotation from the shape's own frame to the body frame: identity for the box; for the
        cylinder, its z axis (coal's and RViz's) onto the body y axis."""
        return _CYLINDER_Z_TO_BODY_Y if self.is_cylinder else np.eye(3)

    def collision_geometry(self) -> coal.CollisionGeometry:
        """The body as a coal shape, in the shape frame (see ``shape_rotation``)."""
        if self.is_cylinder:
            r, length = self.size
            return coal.Cylinder(r, length)
        return coal.Box(*self.size)

    # -- the grasp feature (nozzle) -------------------------------------------------------------
    def feature_segment(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(start g, unit axis a, length l) of the feature's axis, body frame: from the grasp
        point g along the approach axis a to the plane through the centre of mass normal to a,
        l = max(0, -g . a) (the part inside the body is covered by the body)."""
        g = np.asarray(self.grasp_point_body, dtype=float)
        a = np.asarray(self.approach_axis_body, dtype=float)
        a = a / np.linalg.norm(a)
        return g, a, max(0.0, float(-g @ a))

    @property
    def reach_radius(self) -> float:
        """Distance from the centre of mass to the body's farthest point that matters to the
        plan (the grasp point or a corner of the shape's bounding box), m."""
        return max(float(np.linalg.norm(self.grasp_point_body)), float(np.linalg.norm(self.semi_axes)))

    @property
    def has_feature(self) -> bool:
        """Whether the feature is modelled (a radius and a length above 1 mm)."""
        return self.feature_radius > 1e-3 and self.feature_segment()[2] > 1e-3

    def feature_geometry(self) -> tuple[coal.CollisionGeometry, pin.SE3]:
        """The feature as a coal cylinder and its placement in the body frame (the cylinder's
        own z axis along the approach axis, centred on the segment)."""
        g, a, length = self.feature_segment()
        z = np.array([0.0, 0.0, 1.0])
        R = pin.Quaternion.FromTwoVectors(z, a).toRotationMatrix()
        return coal.Cylinder(self.feature_radius, length), pin.SE3(R, g + 0.5 * length * a)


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
        max_step_s: integration step for general tumbling (unused for a steady rotation).
    """

    body: TargetBody
    state: TargetState
    max_step_s: float = 0.01
    _R0: np.ndarray = field(init=False, repr=False)
    _wb0: np.ndarray = field(init=False, repr=False)
    _checkpoints: dict[int, tuple[np.ndarray, np.ndarray]] = field(init=False, repr=False, compare=False)
    _recent: dict[float, tuple[np.ndarray, np.ndarray]] = field(init=False, repr=False, compare=False)
    _inertia_inv: np.ndarray = field(init=False, repr=False, compare=False)
    _steady: bool = field(init=False, repr=False, compare=False)

    CHECKPOINT_S = 0.25
    """General tumbling: the state is kept every this many seconds from ``state.t`` as it is
    first reached, so that a query integrates at most this far (prechecks and verification
    ask for hundreds of instants over a minute)."""

    def __post_init__(self) -> None:
        R0 = quat_to_matrix(self.state.orientation)
        object.__setattr__(self, "_R0", R0)
        object.__setattr__(self, "_wb0", R0.T @ np.asarray(self.state.angular_velocity, dtype=float))
        object.__setattr__(self, "_checkpoints", {0: (R0, self._wb0)})
        object.__setattr__(self, "_recent", {})
        object.__setattr__(self, "_inertia_inv", np.linalg.inv(np.asarray(self.body.inertia, dtype=float)))
        Iw = self.body.inertia @ self._wb0
        n = np.linalg.norm(self._wb0) * np.linalg.norm(Iw)
        object.__setattr__(self, "_steady", bool(n < 1e-12 or np.linalg.norm(np.cross(self._wb0, Iw)) <= 1e-9 * n))

    # -- invariants ---------------------------------------------------------------------------
    @property
    def angular_momentum_com(self) -> np.ndarray:
        """h = R I R^T w about the centre of mass, world, N m s (constant)."""
        return np.asarray(self._R0 @ self.body.inertia @ self._wb0)

    def angular_momentum(self) -> np.ndarray:
        """L_t about the inertial origin, world, N m s: h + c x m v_c (constant)."""
        c = np.asarray(self.state.com_position, dtype=float)
        p = self.body.mass * np.asarray(self.state.com_velocity, dtype=float)
        return self.angular_momentum_com + np.cross(c, p)

    def kinetic_energy(self) -> float:
        """Rotational plus translational kinetic energy, J (constant)."""
        v = np.asarray(self.state.com_velocity, dtype=float)
        return self.kinetic_energy_rotational() + float(0.5 * self.body.mass * v @ v)

    def kinetic_energy_rotational(self) -> float:
        """1/2 w_b . I w_b, J (constant)."""
        return float(0.5 * self._wb0 @ self.body.inertia @ self._wb0)

    @property
    def is_steady_rotation(self) -> bool:
        """True if w is along a principal axis (or zero): then w is constant in time (decided
        once, in ``__post_init__``: queries ask it for every instant)."""
        return self._steady

    @property
    def spin_axis_and_rate(self) -> tuple[np.ndarray, float]:
        """(unit axis, rate [rad/s]) of the angular velocity at ``state.t``, world; the axis
        is z for a target at rest."""
        w = np.asarray(self.state.angular_velocity, dtype=float)
        rate = float(np.linalg.norm(w))
        return (w / rate if rate > 0 else np.array([0.0, 0.0, 1.0])), rate

    # -- state at any time --------------------------------------------------------------------
    def rotation_and_rate(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R(t), w(t)): body -> world rotation and world angular velocity [rad/s]."""
        dt = float(t) - self.state.t
        if self.is_steady_rotation:
            w = self._R0 @ self._wb0
            return pin.exp3(w * dt) @ self._R0, w
        hit = self._recent.get(dt)  # the shape, the feature and the grasp at one instant
        if hit is not None:
            return hit[0].copy(), hit[1].copy()
        k = int(dt / self._checkpoint_s)  # towards zero: the checkpoint between state.t and t
        R, wb = self._checkpoint(k)
        R, wb = self._advance(R, wb, dt - k * self._checkpoint_s)
        if len(self._recent) >= 64:
            self._recent.clear()
        self._recent[dt] = (R, R @ wb)
        return R.copy(), R @ wb

    @property
    def _checkpoint_s(self) -> float:
        """CHECKPOINT_S rounded to a whole number of max_step_s steps (so that a checkpoint is
        reached in steps of exactly max_step_s, and the scheme's order shows in them)."""
        return self.max_step_s * max(1, round(self.CHECKPOINT_S / self.max_step_s))

    def _advance(self, R: np.ndarray, wb: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(R, w_b) integrated over dt (either sign) in equal steps of at most max_step_s."""
        if dt == 0:
            return R, wb
        steps = max(1, math.ceil(abs(dt) / self.max_step_s))
        for _ in range(steps):
            R, wb = self._step(R, wb, dt / steps)
        return R, wb

    def _checkpoint(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The state at state.t + k ``_checkpoint_s``, integrated from the nearest one kept."""
        cache = self._checkpoints
        if k in cache:
            return cache[k]
        sign = 1 if k > 0 else -1
        j = k
        while j not in cache:
            j -= sign
        R, wb = cache[j]
        while j != k:
            R, wb = self._advance(R, wb, sign * self._checkpoint_s)
            j += sign
            cache[j] = (R, wb)
        return R, wb

    def rotations_and_rates(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R, w) at each of ``times`` (s), as ``rotation_and_rate`` gives them, in one march
        forward and one backward from ``state.t`` (``_advance`` between consecutive times)
        rather than one query per time. Shapes (n, 3, 3) and (n, 3)."""
        times = np.asarray(times, dtype=float).ravel()
        Rs = np.empty((len(times), 3, 3))
        ws = np.empty((len(times), 3))
        if self.is_steady_rotation:
            for k, t in enumerate(times):
                Rs[k], ws[k] = self.rotation_and_rate(float(t))
            return Rs, ws
        for sign in (1.0, -1.0):
            order = [k for k in np.argsort(sign * times, kind="stable") if sign * (times[k] - self.state.t) >= 0]
            R, wb, t = self._R0, self._wb0, self.state.t
            for k in order:
                R, wb = self._advance(R, wb, float(times[k]) - t)
                t = float(times[k])
                Rs[k], ws[k] = R, R @ wb
        return Rs, ws

    def _lie_rates(self, _t: float, y: np.ndarray) -> np.ndarray:
        """d/dt (u, w_b) of the module text."""
        u, wb = y[:3], y[3:]
        du = pin.Jlog3(pin.exp3(u)) @ wb
        # Euler's equations, I dw_b/dt = -w_b x I w_b; the cross product of two 3-vectors as
        # pin.skew's matrix (np.cross and np.linalg.solve per step took most of a tumbling
        # target's propagation: 4.3 of 5.3 s profiled over a prechecks and verification)
        dwb = self._inertia_inv @ (pin.skew(self.body.inertia @ wb) @ wb)
        return np.concatenate([du, dwb])

    def _step(self, R: np.ndarray, wb: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        y = rk4_step(self._lie_rates, 0.0, np.concatenate([np.zeros(3), wb]), h)
        return R @ pin.exp3(y[:3]), y[3:]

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

    def retimed(self, t: float) -> TargetMotion:
        """The same motion with its reference state moved to time ``t`` and relabelled as
        t = 0: the motion seen from a plan that starts at ``t``."""
        st = self.state_at(t)
        return TargetMotion(self.body, TargetState(0.0, st.com_position, st.com_velocity, st.orientation, st.angular_velocity), self.max_step_s)

    def shape_placement(self, t: float) -> pin.SE3:
        """Placement (world) of the body's collision shape at t (see ``TargetBody.shape_rotation``)."""
        R, _ = self.rotation_and_rate(t)
        return self._shape_placement(R, t)

    def feature_placement(self, t: float) -> pin.SE3:
        """Placement (world) of the grasp feature's cylinder at t (``TargetBody.feature_geometry``)."""
        R, _ = self.rotation_and_rate(t)
        return self._feature_placement(R, t, self.body.feature_geometry()[1])

    def placements(self, times: np.ndarray) -> list[tuple[pin.SE3, pin.SE3 | None]]:
        """(shape, feature) placements at each of ``times``, as ``shape_placement`` and
        ``feature_placement`` give them (feature None without one), from one march
        (``rotations_and_rates``): a tumbling target's collision checks ask for hundreds of
        instants."""
        Rs, _ = self.rotations_and_rates(np.asarray(times, dtype=float))
        in_body = self.body.feature_geometry()[1] if self.body.has_feature else None
        out: list[tuple[pin.SE3, pin.SE3 | None]] = []
        for R, t in zip(Rs, times, strict=True):
            feature = None if in_body is None else self._feature_placement(R, float(t), in_body)
            out.append((self._shape_placement(R, float(t)), feature))
        return out

    def _shape_placement(self, R: np.ndarray, t: float) -> pin.SE3:
        return pin.SE3(R @ self.body.shape_rotation, self.com_position(t))

    def _feature_placement(self, R: np.ndarray, t: float, in_body: pin.SE3) -> pin.SE3:
        """The feature's placement at t for body rotation R, from its placement in the body
        frame (``TargetBody.feature_geometry``, built once by ``placements``)."""
        return pin.SE3(R, self.com_position(t)) * in_body

    # -- the grasp feature --------------------------------------------------------------------
    def grasps(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``grasp`` at each of ``times`` (s) at once (rotations by ``rotations_and_rates``):
        positions [m], velocities [m/s] and approach axes, world, each of shape (n, 3)."""
        times = np.asarray(times, dtype=float).ravel()
        Rs, ws = self.rotations_and_rates(times)
        r = Rs @ np.asarray(self.body.grasp_point_body, dtype=float)
        c0, v = np.asarray(self.state.com_position, dtype=float), np.asarray(self.state.com_velocity, dtype=float)
        positions = c0 + (times - self.state.t)[:, None] * v + r
        velocities = v + np.cross(ws, r)
        return positions, velocities, Rs @ np.asarray(self.body.approach_axis_body, dtype=float)

    def grasp(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position [m], velocity [m/s], approach axis) of the grasp feature at t, world."""
        R, w = self.rotation_and_rate(t)
        r = R @ self.body.grasp_point_body
        position = self.com_position(t) + r
        velocity = np.asarray(self.state.com_velocity, dtype=float) + np.cross(w, r)
        return position, velocity, R @ self.body.approach_axis_body
