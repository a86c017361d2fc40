"""Independent checks of a plan with numeric Pinocchio and coal. A plan that fails one is not
"solved".

1. Open-loop re-simulation: from the plan's initial state (q_0, v_0 with the Eq. 12 base
   velocity), integrate M(q) dv/dt + b(q, v) = (0, tau(t)) with ``pin.aba`` (RK4 on the
   configuration manifold with ``pin.integrate``, step <= 10 ms) under the plan's own torque
   interpolant, and compare the grasp frame at t_f with the target's grasp point (the target
   propagated by ``ff_planner.target``).
2. Momentum: L and P of the re-simulated chaser (about the inertial origin) must stay at
   their initial values; the drift is reported.
3. Limits: joint positions, rates and torques on the dense samples of the plan.
4. Collisions: coal distances between the URDF collision geometry of non-adjacent chaser
   bodies and between every chaser body and the target's body, along the re-simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_split
from ff_planner.target import TargetMotion

__all__ = ["VerifyTolerances", "Verification", "resimulate", "verify_plan", "target_geometry"]


@dataclass(frozen=True)
class VerifyTolerances:
    grasp_position_m: float = 0.03
    grasp_velocity_mps: float = 0.01
    momentum_relative: float = 1e-3
    """Allowed drift of |L| relative to max(|L_t|, 1 N m s)."""
    limit_relative: float = 0.01
    """Allowed excess over a position/rate/torque limit, relative to the limit."""
    min_clearance_m: float = 0.0
    max_step_s: float = 0.01
    collision_samples: int = 200


@dataclass
class Verification:
    passed: bool
    failures: list[str] = field(default_factory=list)
    final_position_error_m: float = math.nan
    final_velocity_error_mps: float = math.nan
    momentum_drift: float = math.nan
    """max_t |L(t) - L(0)|, N m s (re-simulation)."""
    linear_momentum_drift: float = math.nan
    min_clearance_m: float = math.nan
    closest_pair: str = ""
    limit_excess: dict[str, float] = field(default_factory=dict)
    """Largest excess over each limit kind as a fraction of the limit (<= 0 inside)."""


def resimulate(
    chaser: Chaser, q0: np.ndarray, v0: np.ndarray, tau_of_t, tf: float, *, max_step_s: float = 0.01  # noqa: ANN001
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 integration of the free-floating dynamics with numeric Pinocchio.

    Args:
        tau_of_t: callable t -> arm torques (n_arm,), N m.

    Returns:
        (t, Q, V): sample times (every step) and the states, rows = samples.
    """
    m = chaser.model
    d = m.createData()
    nb = chaser.nv_base
    steps = max(200, math.ceil(tf / max_step_s))
    h = tf / steps
    tau = np.zeros(m.nv)

    def acc(q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        tau[nb:] = tau_of_t(t)
        return pin.aba(m, d, q, v, tau).copy()

    ts = np.linspace(0.0, tf, steps + 1)
    Q = np.zeros((steps + 1, m.nq))
    V = np.zeros((steps + 1, m.nv))
    q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
    Q[0], V[0] = q, v
    for k in range(steps):
        t = ts[k]
        a1 = acc(q, v, t)
        v2 = v + 0.5 * h * a1
        a2 = acc(pin.integrate(m, q, 0.5 * h * v), v2, t + 0.5 * h)
        v3 = v + 0.5 * h * a2
        a3 = acc(pin.integrate(m, q, 0.5 * h * v2), v3, t + 0.5 * h)
        v4 = v + h * a3
        a4 = acc(pin.integrate(m, q, h * v3), v4, t + h)
        q = pin.integrate(m, q, h / 6 * (v + 2 * v2 + 2 * v3 + v4))
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        Q[k + 1], V[k + 1] = q, v
    return ts, Q, V


def target_geometry(target: TargetMotion) -> coal.CollisionGeometry:
    """The target's body as a coal shape (cylinder axis along body y, see TargetBody)."""
    body = target.body
    if body.shape == "box":
        return coal.Box(*body.size)
    r, length = body.size
    return coal.Cylinder(r, length)


def _target_placement(target: TargetMotion, t: float) -> pin.SE3:
    R, _ = target.rotation_and_rate(t)
    if target.body.shape == "cylinder":
        # coal's cylinder axis is z; the target's is body y: rotate z onto y
        R = R @ pin.utils.rpyToMatrix(-math.pi / 2, 0.0, 0.0)
    return pin.SE3(R, target.com_position(t))


def _collision_setup(chaser: Chaser, target: TargetMotion) -> tuple[pin.GeometryModel, int]:
    m = chaser.model
    geom = pin.buildGeomFromUrdfString(m, chaser.urdf_xml, pin.GeometryType.COLLISION)
    target_obj = pin.GeometryObject("target_body", 0, 0, pin.SE3.Identity(), target_geometry(target))
    target_id = geom.addGeometryObject(target_obj)
    objs = geom.geometryObjects
    disabled = chaser.disabled_collision_pairs

    def body(k: int) -> str:
        return m.frames[objs[k].parentFrame].name

    for i in range(len(objs)):
        for j in range(i + 1, len(objs)):
            a, b = objs[i].parentJoint, objs[j].parentJoint
            if i == target_id or j == target_id:
                geom.addCollisionPair(pin.CollisionPair(i, j))
            elif not (a == b or m.parents[a] == b or m.parents[b] == a) and frozenset((body(i), body(j))) not in disabled:
                geom.addCollisionPair(pin.CollisionPair(i, j))
    return geom, target_id


def verify_plan(
    chaser: Chaser,
    target: TargetMotion,
    q0: np.ndarray,
    v0: np.ndarray,
    tf: float,
    tau_of_t,  # noqa: ANN001
    samples: dict[str, np.ndarray],
    tol: VerifyTolerances | None = None,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Verification:
    """Run every check on a plan.

    Args:
        target: the target's motion with its state at t = 0 of the plan.
        q0, v0: the plan's initial state.
        tau_of_t: the plan's torque interpolant.
        samples: dense samples of the plan: ``q_arm``, ``v_arm``, ``tau`` (rows = samples).
        limits: (q_lower, q_upper, v_limit, tau_limit) in force; default: the URDF's.
    """
    tol = tol or VerifyTolerances()
    out = Verification(passed=True)
    ts, Q, V = resimulate(chaser, q0, v0, tau_of_t, tf, max_step_s=tol.max_step_s)

    # 1. grasp at t_f
    m = chaser.model
    d = m.createData()
    fid = chaser.grasp_frame_id()
    pin.forwardKinematics(m, d, Q[-1], V[-1])
    pin.updateFramePlacements(m, d)
    p_tool = d.oMf[fid].translation
    v_tool = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED).linear
    g_pos, g_vel, _ = target.grasp(tf)
    out.final_position_error_m = float(np.linalg.norm(p_tool - g_pos))
    out.final_velocity_error_mps = float(np.linalg.norm(v_tool - g_vel))
    if out.final_position_error_m > tol.grasp_position_m:
        out.failures.append(
            f"re-simulated grasp position error {100 * out.final_position_error_m:.2f} cm > "
            f"{100 * tol.grasp_position_m:.1f} cm"
        )
    if out.final_velocity_error_mps > tol.grasp_velocity_mps:
        out.failures.append(
            f"re-simulated grasp velocity error {100 * out.final_velocity_error_mps:.2f} cm/s > "
            f"{100 * tol.grasp_velocity_mps:.1f} cm/s"
        )

    # 2. momentum conservation
    stride = max(1, len(ts) // 400)
    splits = [momentum_split(chaser, Q[k], V[k]) for k in range(0, len(ts), stride)]
    L0, P0 = splits[0].L, splits[0].P
    out.momentum_drift = float(max(np.linalg.norm(s.L - L0) for s in splits))
    out.linear_momentum_drift = float(max(np.linalg.norm(s.P - P0) for s in splits))
    scale = max(float(np.linalg.norm(target.angular_momentum())), 1.0)
    if out.momentum_drift > tol.momentum_relative * scale:
        out.failures.append(f"angular momentum drifts by {out.momentum_drift:.3g} N m s in re-simulation")

    # 3. limits on the plan's samples
    q_lo, q_hi, v_lim, tau_lim = limits or (chaser.q_arm_lower, chaser.q_arm_upper, chaser.v_arm_limit, chaser.tau_arm_limit)
    checks = {
        "joint position": (samples["q_arm"], q_lo, q_hi),
        "joint rate": (samples["v_arm"], -v_lim, v_lim),
        "joint torque": (samples["tau"], -tau_lim, tau_lim),
    }
    for name, (vals, lo, hi) in checks.items():
        span = np.maximum(np.abs(hi), np.abs(lo))
        excess = np.max(np.maximum(vals - hi, lo - vals) / span)
        out.limit_excess[name] = float(excess)
        if excess > tol.limit_relative:
            j = int(np.argmax(np.max(np.maximum(vals - hi, lo - vals) / span, axis=0)))
            out.failures.append(
                f"{name} limit of {chaser.arm_joint_names[j]} exceeded by {100 * excess:.1f} % of the limit"
            )

    # 4. collisions along the re-simulation
    geom, target_id = _collision_setup(chaser, target)
    gdata = pin.GeometryData(geom)  # placements are re-read from ``geom`` at every update
    idx = np.unique(np.linspace(0, len(ts) - 1, tol.collision_samples).round().astype(int))
    best = math.inf
    for k in idx:
        geom.geometryObjects[target_id].placement = _target_placement(target, ts[k])
        pin.computeDistances(m, d, geom, gdata, Q[k])
        for pair, res in zip(geom.collisionPairs, gdata.distanceResults, strict=True):
            if res.min_distance < best:
                best = res.min_distance
                a = geom.geometryObjects[pair.first].name
                b = geom.geometryObjects[pair.second].name
                out.closest_pair = f"{a} / {b} at t = {ts[k]:.2f} s"
    out.min_clearance_m = float(best)
    if best < tol.min_clearance_m:
        out.failures.append(f"collision: {out.closest_pair}, distance {100 * best:.1f} cm")

    out.passed = not out.failures
    return out
