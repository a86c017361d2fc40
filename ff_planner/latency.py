"""The latency allowance: how far ahead of "now" a plan is started (issue #10, item 2).

A plan begun at clock time t_b starts (its t = 0) at t_b + allowance or later, with the chaser
and the target propagated there, so that it is published before it starts. The allowance is
a floor (a parameter) raised, when learning, to ``margin`` times the longest of the last
``window`` durations of plans that SOLVED (begun -> ready to publish: solve, verification,
conversion), and capped:

    allowance = min(cap, max(floor, margin * max(d_1 .. d_window)))     (the floor wins over the cap)

Only solved plans teach it: a failed search (an infeasible phase, a timeout) says nothing
about how long a plan takes, and learning from them made the allowance run away (issue #22:
78 s after three 60 s infeasible searches). A plan that is ready after its start is not
published (``PlanStatus.LATE``); it was solved, so its duration enters the window and the
next plan starts further ahead, up to the cap. Durations are on the clock the plan's start
is on (the node's: sim time when replaying), s.
"""

from __future__ import annotations

import collections
import math

from ff_planner.errors import RequestError

__all__ = ["LatencyAllowance"]


class LatencyAllowance:
    """The allowance of the module text; not thread-safe (the node's worker owns it)."""

    def __init__(self, floor_s: float, *, learn: bool = True, margin: float = 1.25, window: int = 5, cap_s: float = math.inf) -> None:
        if not (math.isfinite(floor_s) and floor_s >= 0):
            raise RequestError(f"latency allowance must be finite and >= 0 s, got {floor_s}")
        if not (math.isfinite(margin) and margin >= 1):
            raise RequestError(f"latency margin must be >= 1, got {margin}")
        if window < 1:
            raise RequestError(f"latency window must hold at least one plan, got {window}")
        if not (cap_s >= 0):
            raise RequestError(f"latency allowance cap must be >= 0 s, got {cap_s}")
        self.floor_s = float(floor_s)
        self.cap_s = float(cap_s)
        self.learn = learn
        self.margin = float(margin)
        self._recent: collections.deque[float] = collections.deque(maxlen=window)

    def configure(self, floor_s: float, learn: bool, cap_s: float | None = None) -> None:
        """New parameters; the recorded durations are kept."""
        if not (math.isfinite(floor_s) and floor_s >= 0):
            raise RequestError(f"latency allowance must be finite and >= 0 s, got {floor_s}")
        if cap_s is not None and not (cap_s >= 0):
            raise RequestError(f"latency allowance cap must be >= 0 s, got {cap_s}")
        self.floor_s, self.learn = float(floor_s), learn
        if cap_s is not None:
            self.cap_s = float(cap_s)

    def record(self, duration_s: float) -> None:
        """One SOLVED plan's duration, begun -> ready, s (non-finite or negative ones are
        ignored: a clock that jumped back, as a replayed bag's does when it loops). The
        caller records solved plans only (the module text)."""
        if math.isfinite(duration_s) and duration_s >= 0:
            self._recent.append(float(duration_s))

    @property
    def recent_s(self) -> tuple[float, ...]:
        return tuple(self._recent)

    def allowance_s(self) -> float:
        """The allowance now, s."""
        if not self.learn or not self._recent:
            return self.floor_s
        return max(self.floor_s, min(self.cap_s, self.margin * max(self._recent)))
