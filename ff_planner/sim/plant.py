"""The simulated chaser: a free-floating Pinocchio plant driven by joint torques, and a
joint-level tracking controller like ros2_control's joint_trajectory_controller.

Plant: the chaser's URDF model with the base's rotational inertia scaled by
``1 + base_inertia_error`` (the planner keeps the URDF's: the model error of the noise
model). dv/dt = ABA(q, v, tau) (``pin.aba``, zero gravity, no force on the base), integrated
with RK4 on the configuration manifold over one control period, the torque held (zero-order
hold, as a drive applies a command until the next one).

Controller, at ``rate_hz``: the reference (q_ref, v_ref, tau_ff) is read from the trajectory
as a joint_trajectory_controller samples it (positions and rates by cubic Hermite
interpolation between the points, the torque linearly), and

    tau = clip(tau_ff + H(q) (w^2 (q_ref - q) + 2 zeta w (v_ref - v)), -tau_max, tau_max)

with H(q) = M_mm - M_mb M_bb^-1 M_bm the arm's inertia with the base free (M from
``pin.crba`` at the measured q, the planner's model): every joint direction a critically
damped loop of bandwidth w = 2 pi ``bandwidth_hz`` (law ``inertia_weighted``, the default).
Law ``diagonal`` is the per-joint PD of a plain joint_trajectory_controller, Kp_j = H_jj w^2,
Kd_j = 2 zeta H_jj w with H at the start: measured on the Vega case, it is unstable at 2 Hz
and 500 Hz once the arm's inertia is badly conditioned (smallest eigenvalue of H 0.11 kg m^2
against H_11 = 130 kg m^2: the diagonal gains excite the light direction), and its errors
grow to 4 mrad before contact. Before a trajectory starts and after it ends, the reference
is the trajectory's first or last point held at rest, with no feed-forward torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ff_planner.integrate import rk4_step
from ff_planner.model.robot import Chaser

__all__ = ["Plant", "ControllerGains", "JointTrackingController", "floating_arm_inertia"]


class Plant:
    """The true chaser (see the module text).

    Args:
        chaser: the planner's chaser (its URDF model).
        base_inertia_error: relative error of the base's rotational inertia (plant / URDF - 1).
        q, v: the initial state (Pinocchio conventions).
    """

    def __init__(self, chaser: Chaser, base_inertia_error: float, q: np.ndarray, v: np.ndarray) -> None:
        self.chaser = chaser
        model = chaser.model.copy()
        base = model.inertias[1]
        model.inertias[1] = pin.Inertia(base.mass, base.lever, base.inertia * (1.0 + base_inertia_error))
        self.model = model
        self.data = model.createData()
        self.q = np.array(q, dtype=float)
        self.v = np.array(v, dtype=float)
        self.t = 0.0

    def step(self, tau_arm: np.ndarray, dt: float) -> None:
        """Advance by dt (s) with the arm torques held (N m)."""
        tau = np.zeros(self.model.nv)
        tau[self.chaser.nv_base :] = tau_arm
        model, data, nq = self.model, self.data, self.model.nq

        def f(_t: float, x: np.ndarray) -> np.ndarray:
            q, v = x[:nq], x[nq:]
            return np.concatenate([v, pin.aba(model, data, q, v, tau)])

        def retract(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
            return np.concatenate([pin.integrate(model, x[:nq], dx[: model.nv]), x[nq:] + dx[model.nv :]])

        x = rk4_step(f, self.t, np.concatenate([self.q, self.v]), dt, retract)
        self.q, self.v = x[:nq], x[nq:]
        self.t += dt

    def base_placement(self) -> pin.SE3:
        """The base's pose, world (the root joint's placement)."""
        pin.forwardKinematics(self.model, self.data, self.q)
        return self.data.oMi[1].copy()

    def tool(self) -> tuple[pin.SE3, pin.Motion]:
        """The grasp frame's pose and velocity (LOCAL_WORLD_ALIGNED), world."""
        fid = self.chaser.grasp_frame_id()
        pin.forwardKinematics(self.model, self.data, self.q, self.v)
        pin.updateFramePlacements(self.model, self.data)
        return self.data.oMf[fid].copy(), pin.getFrameVelocity(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)


def floating_arm_inertia(chaser: Chaser, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """H(q) = M_mm - M_mb M_bb^-1 M_bm (n_arm x n_arm, kg m^2): the arm's inertia with the base
    free, the Schur complement of the base block of the joint-space inertia (``pin.crba``);
    ``data``: the model's work data to reuse (a new one if None)."""
    data = data if data is not None else chaser.model.createData()
    M = np.array(pin.crba(chaser.model, data, q))
    M = np.triu(M) + np.triu(M, 1).T
    nb = chaser.nv_base
    return M[nb:, nb:] - M[nb:, :nb] @ np.linalg.solve(M[:nb, :nb], M[:nb, nb:])


@dataclass(frozen=True)
class ControllerGains:
    """The feedback law (module text), its per-joint PD gains at the start (N m / rad,
    N m s / rad; used by law ``diagonal``) and the rate the controller runs at."""

    kp: np.ndarray
    kd: np.ndarray
    rate_hz: float
    bandwidth_hz: float
    damping: float
    law: str = "inertia_weighted"

    @classmethod
    def critically_damped(
        cls,
        chaser: Chaser,
        q: np.ndarray,
        bandwidth_hz: float = 2.0,
        damping: float = 1.0,
        rate_hz: float = 500.0,
        law: str = "inertia_weighted",
    ) -> ControllerGains:
        """Kp = H_jj w^2, Kd = 2 zeta H_jj w with H the arm's inertia with the base free,
        H = M_mm - M_mb M_bb^-1 M_bm (M from ``pin.crba`` at q): the inertia a joint drive
        sees on a free-floating base. The fixed-base M_mm is far larger for the joints near
        the base (here up to 10x), and gains sized on it make the loop chatter at the torque
        limits."""
        if law not in ("inertia_weighted", "diagonal"):
            raise ValueError(f"controller law must be 'inertia_weighted' or 'diagonal', got {law!r}")
        m = np.diag(floating_arm_inertia(chaser, q))
        w = 2 * math.pi * bandwidth_hz
        return cls(m * w * w, 2 * damping * m * w, rate_hz, bandwidth_hz, damping, law)

    def to_dict(self) -> dict[str, object]:
        return {
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "rate_hz": self.rate_hz,
            "bandwidth_hz": self.bandwidth_hz,
            "damping": self.damping,
            "law": self.law,
            "equation": (
                "tau = clip(tau_ff + H(q) (w^2 (q_ref - q) + 2 zeta w (v_ref - v)), -tau_max, tau_max), H the arm's floating-base inertia"
                if self.law == "inertia_weighted"
                else "tau = clip(tau_ff + Kp (q_ref - q) + Kd (v_ref - v), -tau_max, tau_max)"
            )
            + ", zero-order hold",
        }


class JointTrackingController:
    """The feed-forward + feedback law of the module text, on the planner's model."""

    def __init__(self, chaser: Chaser, gains: ControllerGains, tau_limit: np.ndarray) -> None:
        self.chaser = chaser
        self.gains = gains
        self.tau_limit = np.asarray(tau_limit, dtype=float)
        self._data = chaser.model.createData()
        """Work data for H(q), reused at every control step."""

    def feedback(self, q: np.ndarray, v: np.ndarray, ref: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """The feedback torque (N m) at the measured (q, v) (full Pinocchio state)."""
        q_ref, v_ref, _ = ref
        nq, nb = self.chaser.nq_base, self.chaser.nv_base
        e, de = q_ref - q[nq:], v_ref - v[nb:]
        g = self.gains
        if g.law == "diagonal":
            return g.kp * e + g.kd * de
        w = 2 * math.pi * g.bandwidth_hz
        return floating_arm_inertia(self.chaser, q, self._data) @ (w * w * e + 2 * g.damping * w * de)

    def torque(self, q: np.ndarray, v: np.ndarray, ref: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """The commanded arm torques (N m), clipped at the limits."""
        return np.clip(ref[2] + self.feedback(q, v, ref), -self.tau_limit, self.tau_limit)
