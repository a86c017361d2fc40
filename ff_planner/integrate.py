"""The one explicit Runge-Kutta step ff_planner integrates with (numeric, NumPy).

Classical RK4 for dx/dt = f(t, x) with a retraction ``retract(x, dx)`` that adds a tangent
increment to a state (``x + dx`` on a vector space; ``pin.integrate`` on a configuration
manifold)::

    k1 = f(t, x)
    k2 = f(t + h/2, retract(x, h/2 k1))
    k3 = f(t + h/2, retract(x, h/2 k2))
    k4 = f(t + h,   retract(x, h k3))
    x+ = retract(x, h/6 (k1 + 2 k2 + 2 k3 + k4))

Users: the target's attitude (``ff_planner.target``, in Lie-algebra coordinates, so the
rotation stays on SO(3)), the chaser's first guesses (``ff_planner.ocp.first_guess``) and the
open-loop re-simulation (``ff_planner.verify``, on Pinocchio's configuration manifold),
which takes the arm torques over time as a ``TorqueProfile``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np

__all__ = ["rk4_step", "vector_retract", "TorqueProfile"]

State = TypeVar("State")


def vector_retract(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """x + dx: the retraction of a vector space."""
    return x + dx


def rk4_step(
    f: Callable[[float, State], np.ndarray],
    t: float,
    x: State,
    h: float,
    retract: Callable[[State, np.ndarray], State] = vector_retract,  # type: ignore[assignment]
) -> State:
    """One RK4 step of length ``h`` (s) from state ``x`` at time ``t`` (see the module text)."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, retract(x, 0.5 * h * k1))
    k3 = f(t + 0.5 * h, retract(x, 0.5 * h * k2))
    k4 = f(t + h, retract(x, h * k3))
    return retract(x, (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))


class TorqueProfile:
    """Arm torques over time: ``profile(t)`` at one time (s -> N m, shape (n_arm,)) and
    ``profile.many(times)`` at many at once (shape (len(times), n_arm)), which ``resimulate``
    uses to evaluate every RK4 stage time in one call."""

    def __init__(self, many: Callable[[np.ndarray], np.ndarray]) -> None:
        self.many = many

    def __call__(self, time_s: float) -> np.ndarray:
        return np.asarray(self.many(np.array([float(time_s)])))[0]
