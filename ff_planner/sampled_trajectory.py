"""A trajectory as a controller receives it: points (time, q, v, tau) from a JointTrajectory,
sampled the way ros2_control's joint_trajectory_controller does between points.

Between two points the position is the cubic Hermite interpolant of (q, v) at both ends (its
derivative is the rate), the feed-forward torque is linear; before the first point the first
is held at rest, after the last the last (no torque), like ``ff_planner.tracking.Executing``.
Times: ``start_s`` on the plant's clock (the message's ``header.stamp``), ``t`` from it, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ff_planner.errors import RequestError
from ff_planner.tracking import JOIN_TOLERANCE_S

__all__ = ["SampledTrajectory"]


@dataclass(frozen=True)
class SampledTrajectory:
    start_s: float
    t: np.ndarray
    """Point times from ``start_s``, strictly increasing, the first 0, s."""
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    """(points, joints): rad, rad/s, N m (zeros when the message has no effort)."""

    def checked(self) -> SampledTrajectory:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise RequestError(f"a trajectory needs at least 2 points, got {t.size}")
        if not np.all(np.isfinite(t)) or t[0] != 0.0 or not np.all(np.diff(t) > 0):
            raise RequestError("trajectory point times must be finite, start at 0 and increase strictly")
        for name, a in (("positions", self.q), ("velocities", self.v), ("effort", self.tau)):
            a = np.asarray(a, dtype=float)
            if a.shape[0] != t.size or a.ndim != 2:
                raise RequestError(f"trajectory {name}: {a.shape} for {t.size} points")
            if not np.all(np.isfinite(a)):
                raise RequestError(f"trajectory {name}: non-finite values")
        if not np.isfinite(self.start_s):
            raise RequestError("trajectory start is not finite")
        return self

    @property
    def end_s(self) -> float:
        return self.start_s + float(self.t[-1])

    def at(self, time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_ref, v_ref, tau_ff) at plant time ``time_s``."""
        local = time_s - self.start_s
        n = self.q.shape[1]
        if local < -JOIN_TOLERANCE_S:
            return self.q[0], np.zeros(n), np.zeros(n)
        if local >= self.t[-1]:
            return (self.q[-1], self.v[-1], self.tau[-1]) if local <= self.t[-1] + JOIN_TOLERANCE_S else (self.q[-1], np.zeros(n), np.zeros(n))
        local = max(local, 0.0)
        k = int(np.searchsorted(self.t, local, side="right") - 1)
        h = float(self.t[k + 1] - self.t[k])
        s = (local - self.t[k]) / h
        q0, q1, v0, v1 = self.q[k], self.q[k + 1], self.v[k], self.v[k + 1]
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
        q = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
        v = (d00 * q0 + d01 * q1) / h + d10 * v0 + d11 * v1
        tau = (1 - s) * self.tau[k] + s * self.tau[k + 1]
        return q, v, tau
