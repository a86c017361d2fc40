"""The simulated chaser in an independent physics engine: MuJoCo (issue #25).

The plant of ``ff_planner.sim.plant`` is Pinocchio, the library the planner itself uses; this
one is MuJoCo, which reads the chaser's URDF with its own parser and integrates its own
equations of motion (recursive Newton-Euler in generalised coordinates, RK4), so that a
closed loop run on both is a cross-check of both. Same interface as ``Plant``: the state in
Pinocchio's conventions, the arm torques held over a control period (zero-order hold).

The model, built from the URDF (``mujoco.MjSpec.from_file``):

- the root link gets the chaser's root joint: for ``planar``, slides along the world x and y
  axes then a hinge about z (MuJoCo qpos = (x, y, θ), qvel = (ẋ, ẏ, θ̇) in the world frame);
  for ``free_flyer``, a free joint (qpos = (p, quaternion w x y z), qvel = (ṗ world, ω body));
- links joined by fixed joints stay bodies of their own (``fusestatic`` off), so the grasp
  frame's link is a body; inertia only from the URDF's ``<inertial>`` (a link without one is
  massless, as in Pinocchio: MuJoCo would otherwise give a tool sphere 0.52 kg);
- zero gravity, no contact (a capture is an equality constraint, not a contact; before
  contact the approach is collision-free, checked with coal), joint ranges as in the URDF;
- integrator RK4 with a fixed step of ``timestep_s`` (default 1 ms), torques applied as
  generalised forces on the arm's degrees of freedom (``qfrc_applied``), held over a call of
  ``step``; the base's rotational inertia scaled by ``1 + base_inertia_error`` (the model
  error of ``ff_planner.sim.noise``, as ``Plant`` does).

Conversions (Pinocchio → MuJoCo): planar q = (x, y, cos θ, sin θ), v = (v_x, v_y, ω) with
(v_x, v_y) in the base frame → qvel = (R(θ) (v_x, v_y), ω); free flyer q = (p, x y z w),
v = (v, ω) both in the base frame → qpos = (p, w x y z), qvel = (R v, ω).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from ff_planner.errors import FFPlannerError, ModelError
from ff_planner.model.robot import Chaser
from ff_planner.target import TargetBody, TargetMotion

__all__ = ["MujocoPlant", "MUJOCO_TIMESTEP_S", "mujoco_model", "GRIP_TIME_CONSTANT_S", "GRIP_IMPEDANCE", "SimulationDiverged"]


class SimulationDiverged(FFPlannerError):
    """The simulated state became non-finite or huge (MuJoCo's bad-qpos/qvel/qacc warnings, on
    which it resets its state silently): the run stops, naming when."""

MUJOCO_TIMESTEP_S = 1e-3
"""MuJoCo's integration step, s: the plant steps at most this long within a control period."""
GRIP_TIME_CONSTANT_S = 0.004
"""The grip's weld constraint (MuJoCo ``solref``, critically damped) settles with this time
constant, s: stiff enough that the grasp point drifts less than 1 micrometre from the tool
while the stack turns (measured: 6e-7 m after 2 s; with MuJoCo's default 0.02 s, 1.5e-5 m and
a momentum drift of 6e-6 relative, the weld's forces acting on points that drifted apart)."""
GRIP_IMPEDANCE = (0.99, 0.999, 0.001, 0.5, 2.0)
"""The weld's ``solimp`` (MuJoCo's constraint impedance d0, d_width, width, midpoint, power):
the constraint holds 99-99.9 % of what it would rigidly, instead of MuJoCo's default 90-95 %.
Measured on the locked stacks (20 s, through capture, 1 ms RK4): the relative drift of the
stack's momentum 7e-9 (S/C), 3.9e-8 (Vega) and 1.6e-7 (a made-up 900 kg box at 3 deg/s, peak
grip force 340 N) against 6.0e-7, 2.9e-7 and 5.3e-6 with the default (peak 225 N there)."""


def _mujoco() -> Any:
    """The ``mujoco`` module, imported where it is used (an engine only some runs need)."""
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - mujoco is in requirements.lock
        raise ModelError(f"the MuJoCo engine needs the 'mujoco' package: {exc}") from exc
    return mujoco


def mujoco_model(
    chaser: Chaser, base_inertia_error: float = 0.0, timestep_s: float = MUJOCO_TIMESTEP_S, target: TargetBody | None = None
) -> Any:
    """The chaser as a ``mujoco.MjModel`` (module text), read from its URDF by MuJoCo; with
    ``target``, the target too: a free body ``target`` (frame at its centre of mass, its
    mass and inertia) and an inactive weld ``grip`` from the grasp frame's link to it.

    Raises:
        ModelError: MuJoCo cannot read the URDF, or the model does not match the planner's
            (joint names and order, the grasp frame's link).
    """
    mujoco = _mujoco()
    if not (math.isfinite(timestep_s) and 0 < timestep_s <= 0.01):
        raise ModelError(f"MuJoCo plant: timestep_s must be in (0, 0.01] s, got {timestep_s}")
    if not (math.isfinite(base_inertia_error) and base_inertia_error > -1):
        raise ModelError(f"MuJoCo plant: base_inertia_error must be finite and > -1, got {base_inertia_error}")
    try:
        spec = mujoco.MjSpec.from_file(str(chaser.urdf_path)) if chaser.urdf_path is not None else mujoco.MjSpec.from_string(chaser.urdf_xml)
    except Exception as exc:
        raise ModelError(f"MuJoCo could not read the chaser's URDF ({chaser.urdf_path or 'text'}): {exc}") from exc
    spec.compiler.fusestatic = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    root = spec.worldbody.first_body()
    if root is None:
        raise ModelError("MuJoCo read no link from the chaser's URDF")
    if chaser.planar:
        for name, kind, axis in (("base_x", "SLIDE", (1, 0, 0)), ("base_y", "SLIDE", (0, 1, 0)), ("base_yaw", "HINGE", (0, 0, 1))):
            root.add_joint(name=name, type=getattr(mujoco.mjtJoint, f"mjJNT_{kind}"), axis=list(axis))
    else:
        root.add_freejoint(name="base")
    if target is not None:
        body = spec.worldbody.add_body(name="target")
        body.add_freejoint(name="target")
        # the body's own axes as principal axes: with MjSpec (MuJoCo 3.3.7) a diagonal
        # ``fullinertia`` of the Vega stage (1228/454/1228 kg m^2) came out sorted with its axes
        # unturned (the spin axis got 454), and an inertial ``iquat`` was not kept
        inertia = np.asarray(target.inertia, dtype=float)
        off = float(np.max(np.abs(inertia - np.diag(np.diag(inertia)))))
        if off > 1e-9 * float(np.max(np.abs(inertia))):
            raise ModelError(f"MuJoCo plant: the target's inertia must be diagonal in its body frame (products of inertia up to {off:g} kg m^2)")
        body.mass, body.explicitinertial, body.inertia = float(target.mass), True, list(np.diag(inertia))
        grip = spec.add_equality(name="grip", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY, name1=chaser.grasp_frame, name2="target")
        grip.active, grip.solref, grip.solimp = False, [GRIP_TIME_CONSTANT_S, 1.0], list(GRIP_IMPEDANCE)
        # the joint locks of the stabilised stack (MujocoPlant.lock_joints), equally stiff
        for name in chaser.arm_joint_names:
            lock = spec.add_equality(name=f"lock_{name}", type=mujoco.mjtEq.mjEQ_JOINT, objtype=mujoco.mjtObj.mjOBJ_JOINT, name1=name)
            lock.active, lock.solref, lock.solimp = False, [GRIP_TIME_CONSTANT_S, 1.0], list(GRIP_IMPEDANCE)
    try:
        model = spec.compile()
    except Exception as exc:
        raise ModelError(f"MuJoCo could not compile the chaser's model: {exc}") from exc
    joints = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    arm = joints[3 if chaser.planar else 1 :][: len(chaser.arm_joint_names)]
    if arm != chaser.arm_joint_names:
        raise ModelError(f"MuJoCo's arm joints {arm} are not the planner's {chaser.arm_joint_names}")
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, chaser.grasp_frame) < 0:
        raise ModelError(f"the grasp frame {chaser.grasp_frame!r} is not a link MuJoCo read from the URDF")
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, root.name)
    model.body_inertia[base] *= 1.0 + base_inertia_error
    return model


class MujocoPlant:
    """The true chaser in MuJoCo (the module text): the interface of ``ff_planner.sim.plant.Plant``.

    Args:
        chaser: the planner's chaser (its URDF, read again by MuJoCo).
        base_inertia_error: relative error of the base's rotational inertia (plant / URDF - 1).
        q, v: the initial state (Pinocchio conventions).
        timestep_s: MuJoCo's RK4 step, s.
    """

    def __init__(
        self,
        chaser: Chaser,
        base_inertia_error: float,
        q: np.ndarray,
        v: np.ndarray,
        timestep_s: float = MUJOCO_TIMESTEP_S,
        target: TargetMotion | None = None,
    ) -> None:
        self._mj = _mujoco()
        self.chaser = chaser
        self.model = mujoco_model(chaser, base_inertia_error, timestep_s, None if target is None else target.body)
        self.data = self._mj.MjData(self.model)
        self._tool = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_BODY, chaser.grasp_frame)
        self._root = 1  # the URDF's root link (body 0 is the world)
        self._nb = 3 if chaser.planar else 6  # MuJoCo's base degrees of freedom
        self._n_arm = len(chaser.arm_joint_names)
        self.t = 0.0
        self.target = target
        """The target's motion before the grip closes (its state in MuJoCo starts there)."""
        self._target = None if target is None else self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_BODY, "target")
        # the equalities by name (MuJoCo's URDF reader may add its own, e.g. for mimic joints)
        eq_id = lambda name: int(self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_EQUALITY, name))  # noqa: E731
        self._grip = eq_id("grip") if target is not None else -1
        self._locks = [eq_id(f"lock_{n}") for n in chaser.arm_joint_names] if target is not None else []
        self._arm_joints = [int(self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_JOINT, n)) for n in chaser.arm_joint_names]
        if target is not None:
            self._set_target(target)
        self.set_state(q, v)

    # -- state in Pinocchio's conventions ---------------------------------------------------------
    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the plant at (q, v), Pinocchio conventions (module text)."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        nq, nv = self.chaser.nq_base, self.chaser.nv_base
        d = self.data
        if self.chaser.planar:
            theta = math.atan2(q[3], q[2])
            c, s = math.cos(theta), math.sin(theta)
            d.qpos[:3] = (q[0], q[1], theta)
            d.qvel[:3] = (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
        else:
            quat = pin.Quaternion(q[6], q[3], q[4], q[5]).normalized()  # (w, x, y, z)
            d.qpos[:7] = (*q[:3], quat.w, quat.x, quat.y, quat.z)
            d.qvel[:6] = (*(quat.matrix() @ v[:3]), *v[3:6])
        d.qpos[self._nq_mj : self._nq_mj + self._n_arm] = q[nq:]
        d.qvel[self._nb : self._nb + self._n_arm] = v[nv:]
        self._mj.mj_forward(self.model, d)

    def _set_target(self, motion: TargetMotion) -> None:
        """The target's free joint at ``motion``'s state at the plant's time (its qpos and qvel
        follow the chaser's: centre of mass, quaternion w x y z, world velocity, body rates)."""
        st = motion.state_at(self.t)
        R, _ = motion.rotation_and_rate(self.t)
        x, y, z, w = st.orientation
        i, j = self._nq_mj + self._n_arm, self._nb + self._n_arm
        self.data.qpos[i : i + 7] = (*st.com_position, w, x, y, z)
        self.data.qvel[j : j + 6] = (*st.com_velocity, *(R.T @ np.asarray(st.angular_velocity, dtype=float)))
        self._mj.mj_forward(self.model, self.data)

    @property
    def _nq_mj(self) -> int:
        return 3 if self.chaser.planar else 7

    @property
    def q(self) -> np.ndarray:
        """The configuration, Pinocchio conventions."""
        d = self.data
        arm = np.array(d.qpos[self._nq_mj : self._nq_mj + self._n_arm])
        if self.chaser.planar:
            x, y, theta = d.qpos[:3]
            return np.concatenate([[x, y, math.cos(theta), math.sin(theta)], arm])
        w, x, y, z = d.qpos[3:7]
        return np.concatenate([d.qpos[:3], [x, y, z, w], arm])

    @property
    def v(self) -> np.ndarray:
        """The velocity, Pinocchio conventions (the base's in its own frame)."""
        d = self.data
        arm = np.array(d.qvel[self._nb : self._nb + self._n_arm])
        if self.chaser.planar:
            theta = d.qpos[2]
            c, s = math.cos(theta), math.sin(theta)
            vx, vy, w = d.qvel[:3]
            return np.concatenate([[c * vx + s * vy, -s * vx + c * vy, w], arm])
        w_, x, y, z = d.qpos[3:7]
        R = pin.Quaternion(w_, x, y, z).normalized().matrix()
        return np.concatenate([R.T @ d.qvel[:3], d.qvel[3:6], arm])

    # -- the Plant interface ----------------------------------------------------------------------
    def step(self, tau_arm: np.ndarray, dt: float, base_torque_world: np.ndarray | None = None) -> None:
        """Advance by dt (s) with the arm torques held (N m): MuJoCo steps of at most
        ``timestep_s``, the last one shortened to end at dt. ``base_torque_world``: a torque on
        the base (world axes, N m; the attitude control's), held too."""
        d, m = self.data, self.model
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self._nb : self._nb + self._n_arm] = tau_arm
        d.xfrc_applied[:] = 0.0
        if base_torque_world is not None:
            d.xfrc_applied[self._root, 3:6] = base_torque_world
        h = float(m.opt.timestep)
        n = max(1, math.ceil(dt / h - 1e-9))
        m.opt.timestep = dt / n
        bad = [int(w) for w in (self._mj.mjtWarning.mjWARN_BADQPOS, self._mj.mjtWarning.mjWARN_BADQVEL, self._mj.mjtWarning.mjWARN_BADQACC)]
        for w in bad:  # counted afresh (a reset leaves them at 1, hiding a second blow-up)
            d.warning[w].number = 0
        try:
            for _ in range(n):
                self._mj.mj_step(m, d)
        finally:
            m.opt.timestep = h
        if any(int(d.warning[w].number) > 0 for w in bad) or not np.all(np.isfinite(d.qvel)):
            raise SimulationDiverged(
                f"MuJoCo: the simulation diverged between t = {self.t:.4f} and {self.t + dt:.4f} s "
                "(a non-finite or huge position, velocity or acceleration; MuJoCo reset its state)"
            )
        self._mj.mj_forward(m, d)  # positions, velocities of the bodies at the new state
        self.t += dt

    def base_placement(self) -> pin.SE3:
        """The base's pose, world."""
        d = self.data
        return pin.SE3(np.array(d.xmat[self._root]).reshape(3, 3), np.array(d.xpos[self._root]))

    def tool(self) -> tuple[pin.SE3, pin.Motion]:
        """The grasp frame's pose and velocity (linear at its origin and angular, both in world
        axes: Pinocchio's LOCAL_WORLD_ALIGNED), world."""
        d, b = self.data, self._tool
        placement = pin.SE3(np.array(d.xmat[b]).reshape(3, 3), np.array(d.xpos[b]))
        twist = np.zeros(6)
        self._mj.mj_objectVelocity(self.model, d, self._mj.mjtObj.mjOBJ_XBODY, b, twist, 0)  # the link frame's (ω, v), world axes
        return placement, pin.Motion(twist[3:], twist[:3])

    # -- the target and the grip ----------------------------------------------------------------
    def target_placement(self) -> tuple[pin.SE3, pin.Motion]:
        """The target's pose (frame at its centre of mass) and velocity (at that centre, world
        axes), as MuJoCo has moved it (torque-free until the grip closes)."""
        if self._target is None:
            raise ModelError("this MuJoCo plant has no target (MujocoPlant(target=...))")
        d, b = self.data, self._target
        twist = np.zeros(6)
        self._mj.mj_objectVelocity(self.model, d, self._mj.mjtObj.mjOBJ_XBODY, b, twist, 0)
        return pin.SE3(np.array(d.xmat[b]).reshape(3, 3), np.array(d.xpos[b])), pin.Motion(twist[3:], twist[:3])

    def grasp_point(self) -> tuple[np.ndarray, np.ndarray]:
        """The grasp point's position and velocity, world (m, m/s), on MuJoCo's target."""
        assert self.target is not None
        pose, twist = self.target_placement()
        r = pose.rotation @ np.asarray(self.target.body.grasp_point_body, dtype=float)
        return pose.translation + r, twist.linear + np.cross(twist.angular, r)

    def close_grip(self) -> None:
        """The grip closes where the tool and the target are now: the weld's relative pose is
        set to the present one (no jump), then it acts (``GRIP_TIME_CONSTANT_S``)."""
        if self._target is None:
            raise ModelError("this MuJoCo plant has no target to grip")
        d, m = self.data, self.model
        p1, p2 = np.array(d.xpos[self._tool]), np.array(d.xpos[self._target])
        R1 = np.array(d.xmat[self._tool]).reshape(3, 3)
        q1_inverse, q_rel = np.zeros(4), np.zeros(4)
        self._mj.mju_negQuat(q1_inverse, np.array(d.xquat[self._tool]))
        self._mj.mju_mulQuat(q_rel, q1_inverse, np.array(d.xquat[self._target]))
        g = self._grip
        m.eq_data[g, 0:3] = 0.0  # the anchor: the target's centre of mass, in its own frame
        m.eq_data[g, 3:6] = R1.T @ (p2 - p1)  # the same point in the tool's frame
        m.eq_data[g, 6:10] = q_rel
        m.eq_data[g, 10] = 1.0
        d.eq_active[g] = 1
        self._mj.mj_forward(m, d)

    def lock_joints(self) -> None:
        """Every arm joint held where it is now by a MuJoCo joint equality (as stiff as the
        grip): the ideal lock of a stack whose drives hold their pose, for the attitude
        control's long run (a drive modelled as a servo at its period would be too soft for the
        target's inertia on the wrist). ``lock_torques`` reads what they take."""
        if self._target is None:
            raise ModelError("this MuJoCo plant has no joint locks (they come with a target)")
        d, m = self.data, self.model
        for j, eq in enumerate(self._locks):
            adr = int(m.jnt_qposadr[self._arm_joints[j]])
            m.eq_data[eq, :] = 0.0
            m.eq_data[eq, 0] = d.qpos[adr] - m.qpos0[adr]  # a one-joint equality holds q - qpos0 = polycoef[0]
            d.eq_active[eq] = 1
        self._mj.mj_forward(m, d)

    def lock_torques(self) -> np.ndarray:
        """The torque each joint lock applies now, N m (0 for a lock not in force)."""
        d = self.data
        out = np.zeros(self._n_arm)
        index = {eq: j for j, eq in enumerate(self._locks)}
        for i in range(d.nefc):
            if d.efc_type[i] == self._mj.mjtConstraint.mjCNSTR_EQUALITY and int(d.efc_id[i]) in index:
                out[index[int(d.efc_id[i])]] = d.efc_force[i]
        return out

    @property
    def gripped(self) -> bool:
        return self._target is not None and bool(self.data.eq_active[self._grip])

    def joint_admittance(self) -> np.ndarray:
        """d(qdd_j)/d(tau_j) of each arm joint now, with every constraint in force (the grip's
        weld included), 1/(kg m^2): a unit torque's acceleration of its own joint, from two
        ``mj_forward`` calls each; the state is left as it was."""
        d, m = self.data, self.model
        saved = np.array(d.qfrc_applied)
        out = np.zeros(self._n_arm)
        try:
            d.qfrc_applied[:] = 0.0
            self._mj.mj_forward(m, d)
            rest = np.array(d.qacc)
            for j in range(self._n_arm):
                d.qfrc_applied[:] = 0.0
                d.qfrc_applied[self._nb + j] = 1.0
                self._mj.mj_forward(m, d)
                out[j] = d.qacc[self._nb + j] - rest[self._nb + j]
        finally:
            d.qfrc_applied[:] = saved
            self._mj.mj_forward(m, d)
        return out

    def grip_force(self) -> tuple[float, float]:
        """The weld's force and torque on the target now (norms, N and N m; 0 while open)."""
        d = self.data
        rows = [i for i in range(d.nefc) if d.efc_type[i] == self._mj.mjtConstraint.mjCNSTR_EQUALITY and d.efc_id[i] == self._grip]
        f = np.array([d.efc_force[i] for i in rows])
        return (float(np.linalg.norm(f[:3])), float(np.linalg.norm(f[3:6]))) if len(f) >= 6 else (0.0, 0.0)

    def _subtree_momentum(self, body: int) -> np.ndarray:
        """(P, L) of the subtree at ``body`` about the world origin (kg m/s, N m s): its mass
        times its centre of mass's velocity, and its angular momentum about that centre moved
        to the origin (after ``mj_subtreeVel``)."""
        m, d = self.model, self.data
        P = float(m.body_subtreemass[body]) * np.array(d.subtree_linvel[body])
        return np.concatenate([P, np.array(d.subtree_angmom[body]) + np.cross(np.array(d.subtree_com[body]), P)])

    def stack_momentum(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The chaser's and the target's momentum together, (P, L) about the world origin, the
        stack's centre of mass (m) and its mass (kg) (``momentum`` for the target's body too)."""
        m, d = self.model, self.data
        self._mj.mj_subtreeVel(m, d)
        bodies = [self._root] + ([] if self._target is None else [self._target])
        h = sum((self._subtree_momentum(b) for b in bodies), np.zeros(6))
        mass = float(sum(m.body_subtreemass[b] for b in bodies))
        centre = sum((float(m.body_subtreemass[b]) * np.array(d.subtree_com[b]) for b in bodies), np.zeros(3)) / mass
        return h, centre, mass

    def stack_state(self, inertia: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The chaser and target together as one body (world, SI): its centre of mass, that
        centre's velocity, and the angular velocity a rigid stack with its angular momentum
        about that centre has, I_stack^-1 L_c (z only for a planar chaser). ``inertia``: the
        ``stack_inertia()`` of this state, if the caller has it."""
        h, centre, mass = self.stack_momentum()
        L_c = h[3:] - np.cross(centre, h[:3])
        inertia = self.stack_inertia() if inertia is None else inertia
        rate = np.array([0.0, 0.0, L_c[2] / inertia[2, 2]]) if self.chaser.planar else np.linalg.solve(inertia, L_c)
        return centre, h[:3] / mass, rate

    def stack_inertia(self) -> np.ndarray:
        """The rotational inertia of the chaser and the target together about their common
        centre of mass, world axes (kg m^2): each body's R I R^T + m (|r|^2 1 - r r^T), r from
        that centre (what the stack has once its joints are locked)."""
        m, d = self.model, self.data
        _, centre, _ = self.stack_momentum()
        total = np.zeros((3, 3))
        for b in range(1, m.nbody):
            mass = float(m.body_mass[b])
            R = np.array(d.ximat[b]).reshape(3, 3)
            r = np.array(d.xipos[b]) - centre
            total += R @ np.diag(m.body_inertia[b]) @ R.T + mass * (float(r @ r) * np.eye(3) - np.outer(r, r))
        return total

    def body_momenta(self) -> dict[str, np.ndarray]:
        """The angular momenta about the world origin (world axes, N m s) of the base link
        alone, of the arm's links together and of the target (zero without one): the root's
        and the first arm link's subtrees (``mj_subtreeVel``), the base's the difference."""
        self._mj.mj_subtreeVel(self.model, self.data)
        first_arm = int(self.model.jnt_bodyid[3 if self.chaser.planar else 1])
        chaser, arm = self._subtree_momentum(self._root)[3:], self._subtree_momentum(first_arm)[3:]
        target = np.zeros(3) if self._target is None else self._subtree_momentum(self._target)[3:]
        return {"base": chaser - arm, "arm": arm, "target": target}

    def momentum_axis(self) -> np.ndarray:
        """The unit axis the momenta of a capture are reported along: z for a planar chaser,
        else the target's angular momentum's (z for a target at rest or none)."""
        if self.chaser.planar or self.target is None:
            return np.array([0.0, 0.0, 1.0])
        L = np.asarray(self.target.angular_momentum(), dtype=float)
        n = float(np.linalg.norm(L))
        return L / n if n > 1e-12 else np.array([0.0, 0.0, 1.0])

    def momentum(self) -> np.ndarray:
        """The chaser's momentum (P, L) about the world origin, world axes (kg m/s, N m s), as
        MuJoCo computes it (the root's subtree, ``_subtree_momentum``)."""
        self._mj.mj_subtreeVel(self.model, self.data)
        return self._subtree_momentum(self._root)
