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
   bodies and between every chaser body and the target's body, along the re-simulation
   (the pairs of ``ff_planner.model.geometry``, the same the NLP keeps apart).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ff_planner.integrate import rk4_step
from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_split
from ff_planner.request import JointLimits
from ff_planner.sampling import Samples
from ff_planner.target import TargetMotion

__all__ = ["VerifyTolerances", "Verification", "resimulate", "verify_plan"]

Configuration = tuple[np.ndarray, np.ndarray]
"""(q, v) of the chaser."""


@dataclass(frozen=True)
class VerifyTolerances:
    """What each check of ``verify_plan`` allows."""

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
    """The outcome of every check; ``failures`` names each failed one with its value."""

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
    tolerances: VerifyTolerances = field(default_factory=VerifyTolerances)

    def to_dict(self) -> dict[str, Any]:
        """The plan file's ``verification`` block (the grasp errors go to ``final_errors``)."""
        return {
            "passed": self.passed,
            "failures": list(self.failures),
            "momentum_drift_nms": self.momentum_drift,
            "linear_momentum_drift_ns": self.linear_momentum_drift,
            "min_clearance_m": self.min_clearance_m,
            "closest_pair": self.closest_pair,
            "limit_excess": dict(self.limit_excess),
            "tolerances": asdict(self.tolerances),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], final_errors: dict[str, Any]) -> Verification:
        """Inverse of ``to_dict``, with the grasp errors from the plan file's ``final_errors``."""

        def num(value: Any, default: float = math.nan) -> float:
            return default if value is None else float(value)

        return cls(
            passed=bool(data.get("passed", False)),
            failures=list(data.get("failures", [])),
            final_position_error_m=num(final_errors.get("position_m")),
            final_velocity_error_mps=num(final_errors.get("velocity_mps")),
            momentum_drift=num(data.get("momentum_drift_nms")),
            linear_momentum_drift=num(data.get("linear_momentum_drift_ns")),
            min_clearance_m=num(data.get("min_clearance_m")),
            closest_pair=str(data.get("closest_pair", "")),
            limit_excess={k: num(v) for k, v in data.get("limit_excess", {}).items()},
            tolerances=VerifyTolerances(**data.get("tolerances", {})),
        )


def resimulate(
    chaser: Chaser,
    q0: np.ndarray,
    v0: np.ndarray,
    tau_of_t: Callable[[float], np.ndarray],
    tf: float,
    *,
    max_step_s: float = 0.01,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RK4 integration of the free-floating dynamics with numeric Pinocchio, on the
    configuration manifold (``ff_planner.integrate.rk4_step`` with ``pin.integrate``).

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

    def rates(t: float, x: Configuration) -> np.ndarray:
        q, v = x
        tau[nb:] = tau_of_t(t)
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


def verify_plan(
    chaser: Chaser,
    target: TargetMotion,
    q0: np.ndarray,
    v0: np.ndarray,
    tf: float,
    tau_of_t: Callable[[float], np.ndarray],
    samples: Samples,
    tol: VerifyTolerances | None = None,
    limits: JointLimits | None = None,
) -> Verification:
    """Run every check on a plan.

    Args:
        target: the target's motion with its state at t = 0 of the plan.
        q0, v0: the plan's initial state.
        tau_of_t: the plan's torque interpolant.
        samples: dense samples of the plan (``q_arm``, ``v_arm``, ``tau`` are checked).
        limits: the limits in force; default: the URDF's.
    """
    tol = tol or VerifyTolerances()
    out = Verification(passed=True, tolerances=tol)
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
    lim = limits or JointLimits.of_chaser(chaser)
    checks = {
        "joint position": (samples.q_arm, lim.q_lower, lim.q_upper),
        "joint rate": (samples.v_arm, -lim.v_limit, lim.v_limit),
        "joint torque": (samples.tau, -lim.tau_limit, lim.tau_limit),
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
    geom, target_id = chaser.geometry.with_target(target.body)
    gdata = pin.GeometryData(geom)  # placements are re-read from ``geom`` at every update
    idx = np.unique(np.linspace(0, len(ts) - 1, tol.collision_samples).round().astype(int))
    best = math.inf
    for k in idx:
        geom.geometryObjects[target_id].placement = target.shape_placement(ts[k])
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
