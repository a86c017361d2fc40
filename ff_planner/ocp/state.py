"""The optimisation state of the free-floating chaser and its map to Pinocchio's q.

State x = (s, dphi): s are "minimal" position coordinates, dphi the arm joint rates. The base
twist is not a state: with no external force the chaser's momentum h = (P, L) about the
inertial origin is constant, so the base twist follows from it algebraically,
  A_b(q) v_b + A_m(q) dphi = h0   (the rows of the centroidal map that the root moves in),
which makes every state on every interpolant conserve momentum exactly (the paper's
non-holonomic constraint, Eq. 4-5). v = (v_b, dphi) is Pinocchio's generalized velocity
(base twist in the base's LOCAL frame, then the arm joint rates).
  * planar root: s = (x, y, theta, phi), q = (x, y, cos theta, sin theta, phi);
    ds/dt = (R(theta) v_lin, w_z, dphi) -- theta is unwrapped, so no angle jumps;
  * free-flyer root: s = (p, quat_xyzw, phi), q = (p, quat / |quat|, phi);
    dp/dt = R v_lin, dquat/dt = 1/2 quat (x) (w, 0), dphi/dt = dphi. The quaternion is
    normalised before every use, so its norm is free (it stays near 1 on the solution).
Control u = tau: the arm joint torques (the base is unactuated: free floating).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ff_planner.model.robot import Chaser

__all__ = ["StateLayout"]


def _quat_rotation(quat: ca.SX) -> ca.SX:
    """Rotation matrix of quaternion (x, y, z, w), normalised first."""
    q = quat / ca.norm_2(quat)
    x, y, z, w = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


@dataclass(frozen=True)
class StateLayout:
    """Sizes and index sets of x = (s, v) for one chaser, and the maps to Pinocchio."""

    chaser: Chaser

    @property
    def planar(self) -> bool:
        return self.chaser.planar

    @property
    def ns(self) -> int:
        """Number of position coordinates s."""
        return (3 if self.planar else 7) + self.chaser.n_arm

    @property
    def nv(self) -> int:
        return self.chaser.model.nv

    @property
    def nx(self) -> int:
        return self.ns + self.chaser.n_arm

    @property
    def n_momentum(self) -> int:
        """Conserved momentum components the root joint moves in: (P_x, P_y, L_z) or (P, L)."""
        return len(self.chaser.momentum_rows)

    @property
    def momentum_rows(self) -> list[int]:
        """Rows of (P, L) (linear first) that ``n_momentum`` refers to (``Chaser.momentum_rows``)."""
        return self.chaser.momentum_rows

    @property
    def nu(self) -> int:
        return self.chaser.n_arm

    @property
    def n_base_s(self) -> int:
        return 3 if self.planar else 7

    @property
    def arm_s(self) -> slice:
        """Arm joint positions phi in x."""
        return slice(self.n_base_s, self.ns)

    @property
    def arm_v(self) -> slice:
        """Arm joint rates dphi in x."""
        return slice(self.ns, self.nx)

    # -- maps ---------------------------------------------------------------------------------
    def q_of(self, s: ca.SX) -> ca.SX:
        """Pinocchio configuration q of position coordinates s (symbolic or numeric)."""
        if self.planar:
            return ca.vertcat(s[0], s[1], ca.cos(s[2]), ca.sin(s[2]), s[3:])
        quat = s[3:7] / ca.norm_2(s[3:7])
        return ca.vertcat(s[0:3], quat, s[7:])

    def sdot(self, s: ca.SX, v: ca.SX) -> ca.SX:
        """ds/dt for velocity v (base twist in the LOCAL frame)."""
        if self.planar:
            c, si = ca.cos(s[2]), ca.sin(s[2])
            return ca.vertcat(c * v[0] - si * v[1], si * v[0] + c * v[1], v[2], v[3:])
        R = _quat_rotation(s[3:7])
        x, y, z, w = s[3], s[4], s[5], s[6]
        wx, wy, wz = v[3], v[4], v[5]
        dquat = 0.5 * ca.vertcat(
            w * wx + y * wz - z * wy,
            w * wy + z * wx - x * wz,
            w * wz + x * wy - y * wx,
            -x * wx - y * wy - z * wz,
        )
        return ca.vertcat(R @ v[0:3], dquat, v[6:])

    def s_of_q(self, q: np.ndarray) -> np.ndarray:
        """Position coordinates s of a numeric Pinocchio configuration q."""
        q = np.asarray(q, dtype=float)
        if self.planar:
            return np.concatenate([q[:2], [np.arctan2(q[3], q[2])], q[4:]])
        return q.copy()

    def x_of_samples(self, base_position: np.ndarray, base_orientation: np.ndarray, q_arm: np.ndarray, v_arm: np.ndarray) -> np.ndarray:
        """OCP states x = (s, dphi) (nx x n) of sampled base poses (world; quaternions
        (x, y, z, w)) and arm positions and rates (rows = samples): the inverse of sampling.
        The planar yaw is unwrapped; free-flyer quaternions are kept on one hemisphere."""
        n = len(q_arm)
        if self.planar:
            yaw = np.unwrap(2.0 * np.arctan2(base_orientation[:, 2], base_orientation[:, 3]))
            base = np.column_stack([base_position[:, 0], base_position[:, 1], yaw])
        else:
            quat = np.array(base_orientation, dtype=float)
            for k in range(1, n):
                if quat[k] @ quat[k - 1] < 0:
                    quat[k] = -quat[k]
            base = np.column_stack([base_position, quat])
        return np.column_stack([base, q_arm, v_arm]).T
