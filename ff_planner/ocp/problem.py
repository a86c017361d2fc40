"""The capture OCP of Jankovic & Kirchner (Eq. 8-12) as symbolic pieces, built once per chaser.

Over t in [0, t_f], state x = (s, dphi) (``ff_planner.ocp.state``), control u = tau (arm);
v = (v_b(q, dphi; h0), dphi) with the base twist from momentum conservation:

  dynamics       dx/dt = (ds/dt(s, v), ABA(q(s), v, (0_base, tau))_arm)    free floating, Eq. 1
  step 1 cost    int tau^T tau dt                                         Eq. 8
  step 2 cost    k1 sqrt(|w_b(t_f)|^2 + eps^2) + int (k2 dphi^T dphi + k3 tau^T tau) dt   Eq. 9
                 (the paper prints the k2 term as phi^T dphi but describes it as the squared
                 joint velocities; we use dphi^T dphi. eps = 1e-4 rad/s smooths |w_b| at 0)
  grasp at t_f   tool position = grasp point, tool velocity = grasp point velocity,   Eq. 10
                 tool approach axis along the feature's axis (two directions e1, e2
                 perpendicular to it; one in the plane for a planar root), tool angular
                 velocity = target angular velocity (its components along e1, e2; w_z planar),
                 and approach axis . feature axis >= 0
  bounds         joint positions, rates, torques; t_min <= t_f <= t_max    Eq. 11 (as variable bounds)
  momentum       |L_bm(t_f)|^2 <= |L_t|^2 and L_bm(t_f) . L_t <= -eps_L   Eq. 6
  energy         T(t_f) <= T_max (optional; T_max = inf disables it)
  collisions     log-superellipsoid and sphere-pair clearances >= 0 at every node (one row
                 per pair, or their smooth minimum >= 0, ``clearance_min``)
  momentum       conserved by construction (v_b from h0). With the base twist as a state
                 instead, a 30-node Chebyshev solution was seen to lose 95 % of L over 60 s
                 (the solver traded discretisation error for momentum), and imposing
                 P, L = const at the nodes made IPOPT stall (near-dependent constraints)

Parameters (what changes between requests, so the NLP is built once): the chaser's momentum
h0 (Eq. 12: P = 0, L = -L_t), the target's reference position and velocity and its
torque-free attitude motion R(t), w(t) from t_ref = 0 or t_f (closed form for a steady spin
and an axisymmetric body's nutation, a Chebyshev fit of the propagated motion for a triaxial
body: ``ff_planner.ocp.target_model``),
grasp feature, shape, L_t, the weights k, the collision margin. All in SI, world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ff_planner.model.robot import Chaser
from ff_planner.ocp.collision import SMOOTH_MIN_SHARPNESS, ChaserCollisionModel, chaser_collision_model, smooth_min, superellipsoid_log
from ff_planner.ocp.state import StateLayout
from ff_planner.ocp.target_model import MotionParameters, motion_symbolic
from ff_planner.target import TargetMotion, perpendicular_pair

__all__ = ["CaptureProblem", "TargetParameters", "OMEGA_EPS", "EQ6_EPS"]

OMEGA_EPS = 1e-4
"""rad/s: smoothing of |w_b(t_f)| in the Mayer term."""
EQ6_EPS = 1e-6
"""N m s: L_bm . L_t <= -EQ6_EPS stands for the strict inequality of Eq. 6."""


def _skew(a: ca.SX) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -a[2], a[1]),
        ca.horzcat(a[2], 0, -a[0]),
        ca.horzcat(-a[1], a[0], 0),
    )


@dataclass(frozen=True)
class TargetParameters:
    """Numeric parameters of one target, packed for the NLP (see :meth:`pack`)."""

    com_ref: np.ndarray
    com_velocity: np.ndarray
    ref_at_tf: bool
    motion: MotionParameters
    """The attitude and rate of the target (``ff_planner.ocp.target_model``), dt = t - t_ref."""
    grasp_point_body: np.ndarray
    approach_axis_body: np.ndarray
    is_cylinder: bool
    semi_axes: np.ndarray
    L_t: np.ndarray
    h0: np.ndarray
    """The chaser's conserved momentum (P, L) on the rows the root moves in, see StateLayout."""
    base_reference: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The chaser's reference base pose that the free flyer's state is a tangent increment
    from (``StateLayout.reference_of``: position, quaternion x y z w); empty for a planar root."""
    feature_radius: float = 0.0
    """Radius of the grasp feature's cylinder, m (0: not modelled)."""
    feature_length: float = 0.0
    """Length of its axis from the grasp point into the body, m (``TargetBody.feature_segment``)."""
    grasp_rotation_body: np.ndarray = field(default_factory=lambda: np.eye(3))
    """The grasp frame at contact in the body frame (``TargetBody.grasp_rotation_body``): its
    x and z columns enter the full (SE(3)) grasp's rows, which the bounds turn on or off."""

    SIZE_FIXED = 3 + 3 + 1 + 3 + 3 + 3 + 3 + 1 + 3 + 3 + 2 + 6 + MotionParameters.SIZE
    MOTION_START = 34
    """Index of the motion block in the packed vector."""

    @classmethod
    def of(
        cls, motion: TargetMotion, *, ref_at_tf: bool, h0: np.ndarray, window_s: float, base_reference: np.ndarray | None = None
    ) -> TargetParameters:
        """The parameters of ``motion`` (its reference state at t = 0, or at t_f if
        ``ref_at_tf``) for a chaser whose conserved momentum is ``h0`` (and whose free-flyer
        state is measured from ``base_reference``, see ``StateLayout``), for plans that end by
        ``window_s`` (s, the largest t_f): the target's attitude is modelled over
        dt in [0, window_s], or [-window_s, 0] from a state at t_f. Raises RequestError if
        the motion cannot be modelled there (``MotionParameters.of``)."""
        body, st = motion.body, motion.state
        window = (-float(window_s), 0.0) if ref_at_tf else (0.0, float(window_s))
        return cls(
            com_ref=np.asarray(st.com_position, dtype=float),
            com_velocity=np.asarray(st.com_velocity, dtype=float),
            ref_at_tf=ref_at_tf,
            motion=MotionParameters.of(motion, window),
            grasp_point_body=np.asarray(body.grasp_point_body, dtype=float),
            approach_axis_body=np.asarray(body.approach_axis_body, dtype=float),
            is_cylinder=body.is_cylinder,
            semi_axes=body.semi_axes,
            L_t=motion.angular_momentum(),
            h0=np.asarray(h0, dtype=float),
            base_reference=np.zeros(0) if base_reference is None else np.asarray(base_reference, dtype=float),
            feature_radius=body.feature_radius if body.has_feature else 0.0,
            feature_length=body.feature_segment()[2] if body.has_feature else 0.0,
            grasp_rotation_body=body.grasp_rotation_body(),
        )

    def pack(self) -> np.ndarray:
        a = self.approach_axis_body / np.linalg.norm(self.approach_axis_body)
        e1, e2 = perpendicular_pair(a)
        return np.concatenate(
            [
                self.com_ref,
                self.com_velocity,
                [1.0 if self.ref_at_tf else 0.0],
                self.grasp_point_body,
                a,
                e1,
                e2,
                [1.0 if self.is_cylinder else 0.0],
                self.semi_axes,
                self.L_t,
                [self.feature_radius, self.feature_length],
                self.grasp_rotation_body[:, 0],
                self.grasp_rotation_body[:, 2],
                self.motion.pack(),
                self.h0,
                self.base_reference,
            ]
        )


CLAMP_SMOOTHING_M = 1e-3
"""Width of the rounded corners of the smooth clamp onto the feature's segment, m."""


def _smooth_clamp(x: ca.SX, upper: ca.SX) -> ca.SX:
    """x clamped to [0, upper] with corners rounded over ``CLAMP_SMOOTHING_M``
    (max(x, 0) ~ (x + sqrt(x^2 + e^2)) / 2): a clamp with kinks makes IPOPT's Newton steps
    zig-zag when a sphere passes the segment's end (measured: 251 instead of 33 step-1
    iterations on the paper's case)."""
    e2 = CLAMP_SMOOTHING_M**2
    lower = 0.5 * (x + ca.sqrt(x * x + e2))
    d = upper - lower
    return upper - 0.5 * (d + ca.sqrt(d * d + e2))


@dataclass
class CaptureProblem:
    """Symbolic functions of the capture OCP for one chaser (built once, reused per request)."""

    chaser: Chaser
    layout: StateLayout = field(init=False)
    collision: ChaserCollisionModel = field(init=False)
    n_target: int = field(init=False)

    def __post_init__(self) -> None:
        self.layout = StateLayout(self.chaser)
        self.n_target = TargetParameters.SIZE_FIXED + self.layout.n_momentum + self.layout.n_reference
        self.collision = chaser_collision_model(self.chaser)
        self._build()

    # -- symbols ------------------------------------------------------------------------------
    def _build(self) -> None:
        layout, ch = self.layout, self.chaser
        sym = ch.symbolic
        x = ca.SX.sym("x", layout.nx)
        u = ca.SX.sym("u", layout.nu)
        t = ca.SX.sym("t")
        tf = ca.SX.sym("tf")
        p = ca.SX.sym("p", self.n_target)
        s, dphi = x[: layout.ns], x[layout.ns :]
        n_fixed, n_h = TargetParameters.SIZE_FIXED, layout.n_momentum
        h0 = p[n_fixed : n_fixed + n_h]  # after the fixed block, see TargetParameters.pack
        ref = p[n_fixed + n_h :]  # the free flyer's reference base pose (StateLayout)
        q = layout.q_of(s, ref)
        nb = ch.nv_base
        Ag, _hg, com = sym.ccrba(q, ca.SX.zeros(layout.nv))
        # momentum about the inertial origin: (P, L) = T(com) A_g v with L = L_g + com x P
        T = ca.SX.eye(6)
        T[3:6, 0:3] = _skew(com)
        A = (T @ Ag)[layout.momentum_rows, :]
        v_b = ca.solve(A[:, :nb], h0 - A[:, nb:] @ dphi)
        v = ca.vertcat(v_b, dphi)
        self.configuration = ca.Function("configuration", [x, p], [q], ["x", "p"], ["q"])
        self.velocity = ca.Function("velocity", [x, p], [v], ["x", "p"], ["v"])
        tau = ca.vertcat(ca.SX.zeros(nb), u)
        a = sym.aba(q, v, tau)
        self.dynamics = ca.Function(
            "dynamics", [x, u, p], [ca.vertcat(layout.sdot(s, v, ref), a[nb:])], ["x", "u", "p"], ["xdot"]
        )

        self.torque_cost = ca.Function("torque_cost", [u], [ca.dot(u, u)])
        kappa = ca.SX.sym("kappa", 3)
        self.bolza_running = ca.Function(
            "bolza_running", [x, u, kappa], [kappa[1] * ca.dot(dphi, dphi) + kappa[2] * ca.dot(u, u)]
        )
        w_b = v[ch.base_angular_velocity_indices]
        self.bolza_terminal = ca.Function(
            "bolza_terminal", [x, p, kappa], [kappa[0] * ca.sqrt(ca.dot(w_b, w_b) + OMEGA_EPS**2)]
        )

        # target: torque-free motion (ff_planner.ocp.target_model) from its reference at t_ref
        com_ref, com_vel, ref_at_tf = p[0:3], p[3:6], p[6]
        r_body, a_body, e1_body, e2_body = p[7:10], p[10:13], p[13:16], p[16:19]
        is_cyl, semi, L_t = p[19], p[20:23], p[23:26]
        feature_r, feature_l = p[26], p[27]
        x_grasp_body, z_grasp_body = p[28:31], p[31:34]
        m0 = TargetParameters.MOTION_START
        dt = t - ref_at_tf * tf
        R_t, w_t = motion_symbolic(p[m0 : m0 + MotionParameters.SIZE], dt)
        c_t = com_ref + com_vel * dt

        # grasp at t_f (evaluate with t = tf)
        g_pos = c_t + R_t @ r_body
        g_vel = com_vel + ca.cross(w_t, R_t @ r_body)
        a_w, e1_w, e2_w = R_t @ a_body, R_t @ e1_body, R_t @ e2_body
        self.target_grasp = ca.Function(
            "target_grasp", [t, tf, p], [g_pos, g_vel, a_w, w_t], ["t", "tf", "p"], ["position", "velocity", "approach_axis", "angular_velocity"]
        )
        """The grasp feature at time t as the NLP models it: position [m], velocity [m/s],
        approach axis and the target's angular velocity [rad/s], world."""
        p_tool, R_tool = sym.frame_placement(ch.grasp_frame)(q)
        v_tool, w_tool = sym.frame_velocity(ch.grasp_frame)(q, v)
        y_tool = R_tool[:, 1]  # the tool approaches along its +y axis (see the URDFs)
        if layout.planar:
            eq = [
                (p_tool - g_pos)[0:2],
                (v_tool - g_vel)[0:2],
                ca.dot(y_tool, e1_w),
                w_tool[2] - w_t[2],
            ]
            names = ["position x", "position y", "velocity x", "velocity y", "approach axis", "angular rate z"]
        else:
            eq = [
                p_tool - g_pos,
                v_tool - g_vel,
                ca.vertcat(ca.dot(y_tool, e1_w), ca.dot(y_tool, e2_w)),
                ca.vertcat(ca.dot(w_tool - w_t, e1_w), ca.dot(w_tool - w_t, e2_w)),
            ]
            names = [f"position {c}" for c in "xyz"] + [f"velocity {c}" for c in "xyz"]
            names += ["approach axis e1", "approach axis e2", "angular rate e1", "angular rate e2"]
        self.grasp_equality_names = names
        at_tf = {"ex": [ca.vertcat(*eq), ca.dot(y_tool, a_w)]}
        eq_tf, align_tf = ca.substitute(at_tf["ex"], [t], [tf])
        self.grasp_equality = ca.Function("grasp_equality", [x, tf, p], [eq_tf])
        self.grasp_alignment = ca.Function("grasp_alignment", [x, tf, p], [align_tf])
        # the full (SE(3)) grasp, 3D only: the tool's roll about the approach axis (its +x
        # in the feature's x-y plane, on the +x side) and the angular rate along the axis;
        # a request turns these rows on or off by their bounds (NLPBounds.full_grasp)
        x_tool = R_tool[:, 0]
        full = [ca.dot(x_tool, R_t @ z_grasp_body), ca.dot(w_tool - w_t, a_w)]
        full_tf, full_align_tf = ca.substitute([ca.vertcat(*full), ca.dot(x_tool, R_t @ x_grasp_body)], [t], [tf])
        self.has_full_grasp = not layout.planar
        self.grasp_full = ca.Function("grasp_full", [x, tf, p], [full_tf if self.has_full_grasp else ca.SX(0, 1)])
        self.grasp_full_alignment = ca.Function("grasp_full_alignment", [x, tf, p], [full_align_tf if self.has_full_grasp else ca.SX(0, 1)])
        self.grasp_full_names = ["tool roll about the approach axis", "angular rate along the approach axis"]

        # Eq. 6 on the arm's momentum at t_f, and the kinetic energy
        L_bm = Ag[3:6, nb:] @ v[nb:]
        self.eq6 = ca.Function("eq6", [x, p], [ca.vertcat(ca.dot(L_bm, L_bm) - ca.dot(L_t, L_t), ca.dot(L_bm, L_t))])
        self.kinetic_energy = ca.Function("kinetic_energy", [x, p], [sym.kinetic_energy(q, v)])

        # collisions at time t
        margin = ca.SX.sym("margin")
        cm = self.collision
        centers = []
        for sp in cm.spheres:
            pj, Rj = sym.joint_placement(ch.model.names[sp.joint])(q)
            centers.append(pj + Rj @ ca.DM(sp.center))
        clear = []
        names = [f"{cm.spheres[i].body} / {cm.spheres[j].body}" for i, j in cm.sphere_pairs]
        names += [f"{cm.boxes[b].body} / {cm.spheres[i].body}" for b, i in cm.box_pairs]
        names += [f"{sp.body} / target" for sp in cm.spheres]
        feature_spheres = cm.feature_spheres
        names += [f"{cm.spheres[i].body} / grasp feature" for i in feature_spheres]
        self.clearance_names = names
        """Bodies of each clearance row (sphere pairs, box-sphere pairs, sphere-target)."""
        for i, j in cm.sphere_pairs:
            d = centers[i] - centers[j]
            need = cm.spheres[i].radius + cm.spheres[j].radius + margin
            clear.append((ca.dot(d, d) - need**2) / need**2)
        for b, i in cm.box_pairs:
            box = cm.boxes[b]
            pj, Rj = sym.joint_placement(ch.model.names[box.joint])(q)
            Rb = Rj @ ca.DM(box.placement.rotation)
            pb = pj + Rj @ ca.DM(box.placement.translation)
            local = Rb.T @ (centers[i] - pb)
            clear.append(superellipsoid_log(local, ca.DM(box.half_extents), cm.spheres[i].radius + margin, 0.0))
        for i, sp in enumerate(cm.spheres):
            local = R_t.T @ (centers[i] - c_t)
            clear.append(superellipsoid_log(local, semi, sp.radius + margin, is_cyl))
        # the grasp feature: a cylinder of radius feature_r on the segment g + a s, 0 <= s <= l
        # (body frame); a sphere keeps |p - nearest point| >= rho + r + margin. Off (row = 1)
        # when feature_r = 0.
        has_feature = ca.if_else(feature_r > 0, 1.0, 0.0)
        for i in feature_spheres:
            local = R_t.T @ (centers[i] - c_t)
            along = _smooth_clamp(ca.dot(local - r_body, a_body), feature_l)
            gap = local - r_body - along * a_body
            need = cm.spheres[i].radius + feature_r + margin
            clear.append(has_feature * (ca.dot(gap, gap) - need**2) / need**2 + (1.0 - has_feature))
        self.n_clearances = len(clear)
        self.clearance = ca.Function("clearance", [x, t, tf, p, margin], [ca.vertcat(*clear)])
        self.clearance_min = ca.Function(
            "clearance_min", [x, t, tf, p, margin], [smooth_min(ca.vertcat(*clear), SMOOTH_MIN_SHARPNESS)]
        )
        """One row, the smooth minimum of ``clearance`` (``ff_planner.ocp.collision.smooth_min``):
        >= 0 implies every clearance row >= 0."""
