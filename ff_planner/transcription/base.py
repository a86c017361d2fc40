"""The interface every transcription implements."""

from __future__ import annotations

from abc import ABC, abstractmethod

import casadi as ca
import numpy as np

from ff_planner.errors import SettingsError

__all__ = ["Transcription"]


class Transcription(ABC):
    """Nodes, defects, quadrature and interpolant of one direct transcription.

    Time is normalised: t = tau t_f with tau in [0, 1], tau_0 = 0, tau_{N-1} = 1.
    """

    name: str
    integrates: bool = False
    """True if the states between the nodes come from integrating the torques (shooting), not
    from ``interpolation_matrix``."""

    def __init__(self, nodes: int) -> None:
        if nodes < 3:
            raise SettingsError(f"{type(self).__name__}: needs at least 3 nodes, got {nodes}")
        self.nodes = nodes

    @property
    @abstractmethod
    def tau(self) -> np.ndarray:
        """Normalised node times, increasing, tau[0] = 0 and tau[-1] = 1."""

    @abstractmethod
    def defects(self, X: ca.MX, F: ca.MX, tf: ca.MX) -> ca.MX:
        """Collocation defects (zero when X solves dx/dt = f): X, F are nx x N."""

    @abstractmethod
    def integral(self, g: ca.MX, tf: ca.MX) -> ca.MX:
        """Quadrature of int_0^t_f g dt from node values g (1 x N)."""

    @property
    def between_nodes(self) -> np.ndarray:
        """Extra normalised times where bounds must also hold: empty if the interpolant stays
        within the node values' bounds (piecewise linear), else three points in each interval
        (at 1/4, 1/2, 3/4): a global polynomial can overshoot between the nodes."""
        tau = self.tau
        return np.concatenate([tau[:-1] + f * np.diff(tau) for f in (0.25, 0.5, 0.75)])

    @abstractmethod
    def interpolation_matrix(self, tau_query: np.ndarray) -> np.ndarray:
        """W (len(tau_query) x N) such that values at tau_query = W @ node values."""

    def control_interpolation_matrix(self, tau_query: np.ndarray) -> np.ndarray:
        """As ``interpolation_matrix``, for the controls (the same unless the transcription
        represents controls otherwise, see ``hp_radau``)."""
        return self.interpolation_matrix(tau_query)

    def control_equalities(self) -> np.ndarray | None:
        """C (m x N) with C u = 0 for every control row u (1 x N) the transcription needs
        (for example a node control that no defect or quadrature sees), or None."""
        return None

    @property
    def defect_nodes(self) -> np.ndarray:
        """Node index of each defect column (``defects`` returns nx x len(defect_nodes))."""
        return np.arange(self.nodes)
