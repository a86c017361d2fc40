"""Interpolation of a plan's samples: cubic Hermite with derivatives, uniform time grids (s)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["hermite", "uniform_times"]


def hermite(t: np.ndarray, y: np.ndarray, dy: np.ndarray, tq: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of samples ``y`` (rows at times ``t``) with derivatives
    ``dy`` at the times ``tq`` (clipped to the span): exact for cubics, error O(h^4)."""
    t = np.asarray(t, dtype=float)
    tq = np.clip(np.asarray(tq, dtype=float), t[0], t[-1])
    k = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)
    h = (t[k + 1] - t[k])[:, None]
    s = ((tq - t[k])[:, None]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return np.asarray(h00 * y[k] + h10 * h * dy[k] + h01 * y[k + 1] + h11 * h * dy[k + 1])


def uniform_times(tf: float, period_s: float) -> np.ndarray:
    """0 .. t_f in equal steps of at most ``period_s`` (both ends included)."""
    n = max(2, math.ceil(tf / period_s - 1e-9) + 1)
    return np.linspace(0.0, tf, n)
