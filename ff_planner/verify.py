"""Independent checks of a plan with numeric Pinocchio and coal. A plan that fails one is not
"solved". Every check's value and tolerance goes into the plan file (``verification.checks``).

1. Open-loop re-simulation: from the plan's initial state (q_0, v_0 with the Eq. 12 base
   velocity), integrate M(q) dv/dt + b(q, v) = (0, tau(t)) with ``pin.aba`` (RK4 on the
   configuration manifold with ``pin.integrate``, steps aligned with the samples, at most
   ``max_step_s``) under the solution's own torque interpolant. At t_f the grasp frame must
   meet the grasp feature of the target (propagated by ``ff_planner.target``) as the NLP
   imposes it (Eq. 10): position, linear velocity, approach axis (tool +y along the feature's
   axis) and angular rate (the components of w_tool - w_target perpendicular to that axis).
   A second re-simulation replays what the plan file carries, the torque *samples*
   interpolated linearly, as a user with their own tools would ("file replay"; it runs when
   the solution's own interpolant is given): at t_f its grasp frame must meet the feature in
   the same terms ("file replay position", "file replay velocity", "file replay approach
   axis", "file replay angular rate", and "file replay tool roll" where the whole pose is
   matched), and along the whole path its
   grasp frame must stay within ``file_replay_path_m`` (1 mm, CONTRACTS.md) of the
   solution's re-simulation, compared at the same steps ("file replay path": the largest
   distance and its time).
2. Momentum: at t_0 the chaser's momentum is the pre-load, L_c(0) = -L_t and P = 0 (Eq. 12, L_t
   about the centre of mass of the stack the capture makes, ``momentum.momentum_to_balance``;
   on the components the root joint moves in: P_x, P_y, L_z for a planar root);
   along the re-simulation L must keep its initial value (the drift is reported).
3. Limits: joint positions, rates and torques on every sample of the plan, and positions and
   rates along the re-simulation and along the file replay (excess relative to the limit;
   "joint position limit (re-simulated)", "joint rate limit (file replay)", ...).
4. Collisions: coal distances between the URDF collision geometry of non-adjacent chaser
   bodies, between every chaser body and the target's body, and between every body but the
   gripper and the grasp feature (nozzle), along the re-simulation (the pairs of
   ``ff_planner.model.geometry``, the same the NLP keeps apart). The NLP imposes its
   clearances at its nodes only (with ``collision_margin_m`` to spare); this check runs
   between them, at least every ``collision_period_s`` and ``collision_samples`` times, so a
   plan that cuts a corner between nodes fails here, naming the pair and the time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ff_planner.checks import Check, Remedy, Verification, VerifyTolerances
from ff_planner.integrate import TorqueProfile, rk4_step
from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_split, momentum_to_balance
from ff_planner.request import JointLimits
from ff_planner.sampling import Samples
from ff_planner.target import TargetMotion

__all__ = ["VerifyTolerances", "Check", "Remedy", "Verification", "resimulate", "verify_plan", "linear_interpolant", "TOOL_AXIS"]

Configuration = tuple[np.ndarray, np.ndarray]
"""(q, v) of the chaser."""

TOOL_AXIS = 1
"""The grasp frame approaches along its +y axis (column 1 of its rotation), see the URDFs."""


def linear_interpolant(t: np.ndarray, values: np.ndarray) -> TorqueProfile:
    """time [s] -> values linearly interpolated between samples (rows of ``values`` at ``t``),
    held at the ends: how a consumer of the plan file reads its torques."""
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)

    def many(times: np.ndarray) -> np.ndarray:
        times = np.asarray(times, dtype=float)
        return np.stack([np.interp(times, t, col) for col in values.T], axis=1)

    return TorqueProfile(many)


def resimulate(
    chaser: Chaser,
    q0: np.ndarray,
    v0: np.ndarray,
    tau_of_t: Callable[[float], np.ndarray],
    tf: float,
    *,
    max_step_s: float = 0.01,
    min_steps: int = 200,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 integration of the free-floating dynamics with numeric Pinocchio, on the
    configuration manifold (``ff_planner.integrate.rk4_step`` with ``pin.integrate``), with
    ``max(min_steps, ceil(tf / max_step_s))`` equal steps.

    Args:
        tau_of_t: callable t -> arm torques (n_arm,), N m; a ``TorqueProfile`` is evaluated
            at all stage times in one call.

    Returns:
        (t, Q, V): sample times (every step) and the states, rows = samples.
    """
    m = chaser.model
    d = m.createData()
    nb = chaser.nv_base
    steps = max(min_steps, math.ceil(tf / max_step_s))
    h = tf / steps
    tau = np.zeros(m.nv)
    # RK4 asks for the torque at t, twice at t + h/2 and at t + h, which is the next step's t:
    # each distinct time is evaluated once (the interpolants cost as much as the ABA)
    # (every stage time is a whole number of half steps: that number is the key)
    recent: dict[int, np.ndarray] = {}
    many = getattr(tau_of_t, "many", None)
    table = None if many is None else np.asarray(many(np.arange(2 * steps + 1) * (h / 2.0)), dtype=float)

    def torque(t: float) -> np.ndarray:
        key = round(2.0 * t / h)
        if table is not None:
            return table[key]
        hit = recent.get(key)
        if hit is None:
            if len(recent) >= 4:
                recent.clear()
            hit = recent[key] = np.asarray(tau_of_t(t), dtype=float)
        return hit

    def rates(t: float, x: Configuration) -> np.ndarray:
        q, v = x
        tau[nb:] = torque(t)
        return np.concatenate([v, pin.aba(m, d, q, v, tau)])

    def retract(x: Configuration, dx: np.ndarray) -> Configuration:
        q, v = x
        return pin.integrate(m, q, dx[: m.nv]), v + dx[m.nv :]

    ts = np.linspace(0.0, tf, steps + 1)
    Q = np.zeros((steps + 1, m.nq))
    V = np.zeros((steps + 1, m.nv))
    x: Configuration = (np.array(q0, dtype=float), np.array(v0, dtype=float))
    Q[0], V[0] = x
    for k in range(steps):
        x = rk4_step(rates, ts[k], x, h, retract)
        Q[k + 1], V[k + 1] = x
    return ts, Q, V


def _limit_excess(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[float, int, int]:
    """(largest excess relative to the limit, its sample, its joint); <= 0 inside."""
    span = np.maximum(np.abs(hi), np.abs(lo))
    rel = np.maximum(values - hi, lo - values) / span
    k, j = np.unravel_index(int(np.argmax(rel)), rel.shape)
    return float(rel[k, j]), int(k), int(j)


@dataclass(frozen=True)
class _ContactTarget:
    """What the grasp frame must meet at t_f (world frame): the grasp point's position (m) and
    velocity (m/s), the feature's unit approach axis, the target's angular velocity (rad/s),
    the feature's +x axis (for ``grasp_match: full``) and whether all of SE(3) is matched."""

    position: np.ndarray
    velocity: np.ndarray
    axis: np.ndarray
    omega: np.ndarray
    x_feature: np.ndarray
    full: bool


def _contact_checks(
    out: Verification, tol: VerifyTolerances, c: _ContactTarget, tool: pin.SE3, twist: pin.Motion, *, prefix: str, detail: str
) -> None:
    """The grasp checks at t_f (Eq. 10) of one re-simulation's tool placement and twist
    (``LOCAL_WORLD_ALIGNED``): position, linear velocity, approach axis (tool +y against the
    feature's axis, deg), the angular rate w_tool - w_target (its components across the axis,
    or all three with ``full``, deg/s) and, with ``full``, the tool's roll about the axis (its
    +x against the feature's, both across the axis, deg). Named ``prefix`` + "grasp position",
    ..., e.g. "file replay approach axis"."""
    fix = Remedy.SAMPLES if prefix else Remedy.NODES
    cos_axis = float(np.clip(tool.rotation[:, TOOL_AXIS] @ c.axis, -1.0, 1.0))
    dw = twist.angular - c.omega
    dw_perp = dw - (dw @ c.axis) * c.axis
    names = ("grasp position", "grasp velocity") if not prefix else ("position", "velocity")
    out._add(prefix + names[0], float(np.linalg.norm(tool.translation - c.position)), tol.grasp_position_m, "m", detail=detail, remedy=fix)
    out._add(prefix + names[1], float(np.linalg.norm(twist.linear - c.velocity)), tol.grasp_velocity_mps, "m/s", detail=detail, remedy=fix)
    out._add(prefix + "approach axis", math.degrees(math.acos(cos_axis)), tol.approach_axis_deg, "deg", detail=detail, remedy=fix)
    if c.full:
        x_tool = tool.rotation[:, 0] - (tool.rotation[:, 0] @ c.axis) * c.axis
        roll = math.degrees(math.atan2(float(np.linalg.norm(np.cross(x_tool, c.x_feature))), float(x_tool @ c.x_feature)))
        out._add(prefix + "tool roll", roll, tol.approach_axis_deg, "deg", detail=_joined("grasp_match full", detail), remedy=fix)
        rate = math.degrees(float(np.linalg.norm(dw)))
        out._add(prefix + "angular rate", rate, tol.angular_rate_deg_s, "deg/s", detail=_joined("all three components", detail), remedy=fix)
    else:
        out._add(prefix + "angular rate", math.degrees(float(np.linalg.norm(dw_perp))), tol.angular_rate_deg_s, "deg/s", detail=detail, remedy=fix)


def _joined(*parts: str) -> str:
    return ", ".join(p for p in parts if p)


def _tool_position(chaser: Chaser, d: pin.Data, fid: int, q: np.ndarray) -> np.ndarray:
    """The grasp frame's position at configuration ``q``, world, m."""
    pin.framesForwardKinematics(chaser.model, d, q)
    return np.array(d.oMf[fid].translation)


def verify_plan(
    chaser: Chaser,
    target: TargetMotion,
    q0: np.ndarray,
    v0: np.ndarray,
    samples: Samples,
    tol: VerifyTolerances | None = None,
    limits: JointLimits | None = None,
    *,
    tau_of_t: Callable[[float], np.ndarray] | None = None,
    momentum0: np.ndarray | None = None,
) -> Verification:
    """Run every check on a plan.

    Args:
        target: the target's motion with its state at t = 0 of the plan.
        q0, v0: the plan's initial state.
        samples: the plan's samples (``t``, ``q_arm``, ``v_arm``, ``tau`` are used).
        limits: the limits in force; default: the URDF's.
        tau_of_t: the solution's own torque interpolant; default: the samples interpolated
            linearly (then the file replay is the main re-simulation).
        momentum0: the momentum h = (P, L) the plan must start with (a measured chaser's
            A(q0) v0, world, about the origin); default: the Eq. 12 pre-load (0, -L_t), L_t
            about the stack's centre of mass (``momentum.momentum_to_balance``).
    """
    tol = tol or VerifyTolerances()
    out = Verification(passed=True, tolerances=tol)
    t = np.asarray(samples.t, dtype=float)
    tf = float(t[-1])
    per_sample = max(1, math.ceil((tf / (len(t) - 1)) / tol.max_step_s))
    steps = (len(t) - 1) * per_sample  # step boundaries on the samples: the kinks of the replay
    file_torque = linear_interpolant(t, samples.tau)
    ts, Q, V = resimulate(chaser, q0, v0, tau_of_t or file_torque, tf, max_step_s=tol.max_step_s, min_steps=steps)
    L_t = momentum_to_balance(chaser, q0, target)  # the pre-load's (Eq. 12)
    scale = max(float(np.linalg.norm(L_t)), 1.0)
    m = chaser.model
    d = m.createData()
    fid = chaser.grasp_frame_id()
    g_pos, g_vel, g_axis = target.grasp(tf)
    R_target, w_target = target.rotation_and_rate(tf)
    full = target.body.grasp_match == "full" and not chaser.planar

    def tool_at(q: np.ndarray, v: np.ndarray) -> tuple[pin.SE3, pin.Motion]:
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        return d.oMf[fid].copy(), pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)

    # 1. grasp at t_f, as Eq. 10 imposes it, for the solution's re-simulation ...
    tool, twist = tool_at(Q[-1], V[-1])
    out.final_position_error_m = float(np.linalg.norm(tool.translation - g_pos))
    out.final_velocity_error_mps = float(np.linalg.norm(twist.linear - g_vel))
    x_feature = R_target @ target.body.grasp_rotation_body()[:, 0] if full else np.zeros(3)
    contact = _ContactTarget(g_pos, g_vel, g_axis / np.linalg.norm(g_axis), w_target, x_feature, full)
    _contact_checks(out, tol, contact, tool, twist, prefix="", detail="")
    replay: tuple[np.ndarray, np.ndarray] | None = None
    if tau_of_t is not None:
        # ... and for the plan file's replay: the same five (six) checks, "file replay ..."
        ts_f, Qf, Vf = resimulate(chaser, q0, v0, file_torque, tf, max_step_s=tol.max_step_s, min_steps=steps)
        replay = (Qf, Vf)
        tool_f, twist_f = tool_at(Qf[-1], Vf[-1])
        detail = f"torque samples every {1000 * tf / (len(t) - 1):.3g} ms, linear"
        _contact_checks(out, tol, contact, tool_f, twist_f, prefix="file replay ", detail=detail)
        # the whole path: both re-simulations step on the same grid (same tf, same steps)
        assert len(ts_f) == len(ts)
        gap = np.array([np.linalg.norm(_tool_position(chaser, d, fid, Qf[k]) - _tool_position(chaser, d, fid, Q[k])) for k in range(len(ts))])
        k_max = int(np.argmax(gap))
        out._add(
            "file replay path",
            float(gap[k_max]),
            tol.file_replay_path_m,
            "m",
            detail=f"largest at t = {ts[k_max]:.3f} s, against the solution's re-simulation; {detail}",
            remedy=Remedy.SAMPLES,
        )

    # 2. momentum: the pre-load at t_0, then conservation
    stride = max(1, len(ts) // 400)
    work = m.createData()
    splits = [momentum_split(chaser, Q[k], V[k], work) for k in range(0, len(ts), stride)]
    L0, P0 = splits[0].L, splits[0].P
    # on the rows the root moves in (a planar chaser holds P_x, P_y, L_z; the rest is projected)
    if momentum0 is None:
        residual = np.concatenate([P0, L0 + L_t])[chaser.momentum_rows]
        detail = "|(P(0), L_c(0) + L_t)|, L_t about the stack's centre of mass"
    else:
        residual = (np.concatenate([P0, L0]) - np.asarray(momentum0, dtype=float))[chaser.momentum_rows]
        detail = "|(P(0), L_c(0)) - the measured chaser's momentum|"
    out._add("initial momentum", float(np.linalg.norm(residual)), tol.momentum_relative * scale, "N m s", detail=detail)
    out.momentum_drift = float(max(np.linalg.norm(s.L - L0) for s in splits))
    out.linear_momentum_drift = float(max(np.linalg.norm(s.P - P0) for s in splits))
    out._add("momentum drift", out.momentum_drift, tol.momentum_relative * scale, "N m s")

    # 3. limits on the plan's samples and along the re-simulation
    lim = limits or JointLimits.of_chaser(chaser)
    names = chaser.arm_joint_names
    nq_b, nv_b = chaser.nq_base, chaser.nv_base
    series = {
        "joint position": (samples.q_arm, lim.q_lower, lim.q_upper, t),
        "joint rate": (samples.v_arm, -lim.v_limit, lim.v_limit, t),
        "joint torque": (samples.tau, -lim.tau_limit, lim.tau_limit, t),
        "joint position (re-simulated)": (Q[:, nq_b:], lim.q_lower, lim.q_upper, ts),
        "joint rate (re-simulated)": (V[:, nv_b:], -lim.v_limit, lim.v_limit, ts),
    }
    if replay is not None:
        Qf, Vf = replay
        series["joint position (file replay)"] = (Qf[:, nq_b:], lim.q_lower, lim.q_upper, ts)
        series["joint rate (file replay)"] = (Vf[:, nv_b:], -lim.v_limit, lim.v_limit, ts)
    for name, (values, lo, hi, times) in series.items():
        excess, k, j = _limit_excess(values, lo, hi)
        out.limit_excess[name] = excess
        kind, paren, where = name.partition(" (")
        label = f"{kind} limit{' (' + where if paren else ''}"  # "joint rate (file replay)" -> "joint rate limit (file replay)"
        # the samples' and the re-simulation's values are the solution's (its interpolant bulges
        # between the nodes): more nodes; the file replay's: denser samples
        fix = Remedy.SAMPLES if where.startswith("file replay") else Remedy.NODES
        out._add(label, excess, tol.limit_relative, "of the limit", detail=f"{names[j]} at t = {times[k]:.3f} s", remedy=fix)

    # 4. collisions along the re-simulation
    scene = chaser.geometry.with_target(target.body)
    geom = scene.model
    gdata = pin.GeometryData(geom)  # placements are re-read from ``geom`` at every update
    n_check = max(tol.collision_samples, math.ceil(ts[-1] / tol.collision_period_s) + 1)
    idx = np.unique(np.linspace(0, len(ts) - 1, n_check).round().astype(int))
    best = math.inf
    for k, _t in zip(idx, scene.place_along(target, ts[idx]), strict=True):
        pin.computeDistances(m, d, geom, gdata, Q[k])
        for pair, res in zip(geom.collisionPairs, gdata.distanceResults, strict=True):
            if res.min_distance < best:
                best = res.min_distance
                a = geom.geometryObjects[pair.first].name
                b = geom.geometryObjects[pair.second].name
                out.closest_pair = f"{a} / {b} at t = {ts[k]:.2f} s"
    out.min_clearance_m = float(best)
    out._add("clearance", out.min_clearance_m, tol.min_clearance_m, "m", detail=out.closest_pair, at_least=True)

    out.passed = not out.failures
    return out
