"""The optimisation state of the free-floating chaser and its map to Pinocchio's q.

State x = (s, dphi): s are minimal position coordinates, dphi the arm joint rates. The base
twist is not a state: with no external force the chaser's momentum h = (P, L) about the
inertial origin is constant, so the base twist follows from it algebraically,
  A_b(q) v_b + A_m(q) dphi = h0   (the rows of the centroidal map that the root moves in),
which makes every state on every interpolant conserve momentum exactly (the paper's
non-holonomic constraint, Eq. 4-5). v = (v_b, dphi) is Pinocchio's generalized velocity
(base twist in the base's LOCAL frame, then the arm joint rates).
  * planar root: s = (x, y, theta, phi), q = (x, y, cos theta, sin theta, phi);
    ds/dt = (R(theta) v_lin, w_z, dphi) -- theta is unwrapped, so no angle jumps;
  * free-flyer root: the base pose lives on SE(3) and s holds its tangent increment from a
    reference pose M_ref (a parameter of the NLP: the base pose at t = 0), s = (xi, phi) with
    xi in R^6 and
        M_base(s) = M_ref (+) xi = M_ref exp6(xi)      (the bridge's ``integrate``),
    so the NLP's variables form a vector space with no norm to keep and no gauge direction
    (a quaternion state has four numbers for three rotations). Its kinematics,
        dxi/dt = d/de [M_ref (-) (M_base(s) (+) e)] at e = 0, applied to v_b
    (the bridge's ``difference`` after ``integrate``; CasADi differentiates it: the inverse of
    exp6's right Jacobian), hold while the base turns less than 2 pi from M_ref; a sampled
    pose is mapped back (``x_of_samples``) by the principal logarithm, continued along the
    samples past pi (up to 2 pi).
Control u = tau: the arm joint torques (the base is unactuated: free floating).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from ff_planner.model.robot import Chaser

__all__ = ["StateLayout"]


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
        return self.n_base_s + self.chaser.n_arm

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
        """Base coordinates in s: (x, y, theta), or the SE(3) tangent increment xi."""
        return 3 if self.planar else 6

    @property
    def n_reference(self) -> int:
        """Size of the reference base pose the NLP takes as a parameter: the free flyer's
        (position, quaternion x y z w), 7; none for the planar root."""
        return 0 if self.planar else 7

    @property
    def arm_s(self) -> slice:
        """Arm joint positions phi in x."""
        return slice(self.n_base_s, self.ns)

    @property
    def arm_v(self) -> slice:
        """Arm joint rates dphi in x."""
        return slice(self.ns, self.nx)

    # -- maps ---------------------------------------------------------------------------------
    def reference_of(self, q: np.ndarray) -> np.ndarray:
        """The reference base pose of the NLP for a start configuration q (numeric): q's base
        pose, the quaternion normalised (empty for the planar root)."""
        q = np.asarray(q, dtype=float)
        if self.planar:
            return np.zeros(0)
        quat = q[3:7] / np.linalg.norm(q[3:7])
        return np.concatenate([q[:3], quat])

    def _base_configuration(self, ref: ca.SX, xi: ca.SX) -> ca.SX:
        """M_ref (+) xi as the free flyer's 7 configuration numbers (the bridge's integrate)."""
        n_arm = self.chaser.n_arm
        q = self.chaser.symbolic.integrate(ca.vertcat(ref, ca.SX.zeros(n_arm)), ca.vertcat(xi, ca.SX.zeros(n_arm)))
        return q[0:7]

    def q_of(self, s: ca.SX, ref: ca.SX) -> ca.SX:
        """Pinocchio configuration q of position coordinates s (symbolic) about the reference
        base pose ``ref`` (``n_reference`` numbers; unused by the planar root)."""
        if self.planar:
            return ca.vertcat(s[0], s[1], ca.cos(s[2]), ca.sin(s[2]), s[3:])
        return ca.vertcat(self._base_configuration(ref, s[0:6]), s[6:])

    def sdot(self, s: ca.SX, v: ca.SX, ref: ca.SX) -> ca.SX:
        """ds/dt for velocity v (base twist in the LOCAL frame), symbolic."""
        if self.planar:
            c, si = ca.cos(s[2]), ca.sin(s[2])
            return ca.vertcat(c * v[0] - si * v[1], si * v[0] + c * v[1], v[2], v[3:])
        n_arm = self.chaser.n_arm
        e = ca.SX.sym("e", 6)
        q_base = self._base_configuration(ref, s[0:6])
        moved = self.chaser.symbolic.integrate(ca.vertcat(q_base, ca.SX.zeros(n_arm)), ca.vertcat(e, ca.SX.zeros(n_arm)))
        xi_of_e = self.chaser.symbolic.difference(ca.vertcat(ref, ca.SX.zeros(n_arm)), moved)[0:6]
        J = ca.substitute(ca.jacobian(xi_of_e, e), e, ca.SX.zeros(6))
        return ca.vertcat(J @ v[0:6], v[6:])

    def s_of_q(self, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Position coordinates s of a numeric Pinocchio configuration q about the reference
        base pose ``ref`` (``reference_of``)."""
        q = np.asarray(q, dtype=float)
        if self.planar:
            return np.concatenate([q[:2], [np.arctan2(q[3], q[2])], q[4:]])
        model = self.chaser.model
        q_ref = np.concatenate([np.asarray(ref, dtype=float), q[7:]])
        q = np.concatenate([q[:3], q[3:7] / np.linalg.norm(q[3:7]), q[7:]])
        return np.concatenate([pin.difference(model, q_ref, q)[0:6], q[7:]])

    def x_of_samples(
        self,
        base_position: np.ndarray,
        base_orientation: np.ndarray,
        q_arm: np.ndarray,
        v_arm: np.ndarray,
        ref: np.ndarray,
        start: np.ndarray | None = None,
    ) -> np.ndarray:
        """OCP states x = (s, dphi) (nx x n) of sampled base poses (world; quaternions
        (x, y, z, w)) and arm positions and rates (rows = samples) about the reference base
        pose ``ref``: the inverse of sampling. The planar yaw is unwrapped and, given
        ``start`` (the position coordinates s of the request's start, ``s_of_q``), moved by
        whole turns to the one nearest the start's yaw: a quaternion and its negative are the
        same attitude but give yaws 2 pi apart, and a warm start 2 pi off its own initial
        state is a defect IPOPT does not recover from in its warm budget (measured: the
        node's re-plans of a 72 s approach began 1.8e3 from feasibility). Free-flyer poses map
        to their tangent increment xi = (v, w) from ``ref``: the principal logarithm, then
        along the samples the same pose's increment nearest the previous one (``_continued``),
        so that a base turning more than pi from ``ref`` (the OCP's increments hold to 2 pi)
        does not jump by a turn."""
        n = len(q_arm)
        if self.planar:
            yaw = np.unwrap(2.0 * np.arctan2(base_orientation[:, 2], base_orientation[:, 3]))
            if start is not None and n:
                yaw = yaw + 2.0 * np.pi * np.round((float(start[2]) - yaw[0]) / (2.0 * np.pi))
            base = np.column_stack([base_position[:, 0], base_position[:, 1], yaw])
        else:
            base = np.array(
                [self.s_of_q(np.concatenate([base_position[k], base_orientation[k], q_arm[k]]), ref)[0:6] for k in range(n)]
            ).reshape(n, 6)
            for k in range(1, n):
                base[k] = _continued(base[k], base[k - 1])
        return np.column_stack([base, q_arm, v_arm]).T


def _continued(xi: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """The increment (v, w) of the pose exp6(xi) whose rotation vector is nearest the previous
    sample's: w scaled to the angle |w| - 2 pi (the same rotation about the flipped axis) when
    that is nearer, with v = J_l(w')^-1 p for the pose's translation p = J_l(w) v
    (J_l(w) = ``pin.Jexp3(-w)``, the left Jacobian of SO(3)), so exp6 of either is the same pose."""
    v, w = xi[:3], xi[3:]
    theta = float(np.linalg.norm(w))
    if theta < 1e-9:
        return xi
    flipped = w * (theta - 2.0 * np.pi) / theta
    if np.linalg.norm(flipped - previous[3:]) >= np.linalg.norm(w - previous[3:]):
        return xi
    p = pin.Jexp3(-w) @ v
    return np.concatenate([np.linalg.solve(pin.Jexp3(-flipped), p), flipped])
