"""Direct multiple shooting with RK4 on piecewise-linear torques (``ff_planner.ocp.stagewise``).

Not a collocation: between two of the N uniform knots the state is the RK4 integration of the
free-floating dynamics under the torque linear between its knot values (``SUBSTEPS`` steps per
interval in the NLP). This class gives the knots, the piecewise-linear torque interpolant
(exact: the torque *is* linear between knots) and, for warm starts and guesses only, the
piecewise-linear interpolant of the states; a plan's states between the knots come from
integrating the torques (``integrates``: ``ff_planner.sampling``), never from this
interpolant.
"""

from __future__ import annotations

import casadi as ca

from ff_planner.errors import SettingsError
from ff_planner.transcription.trapezoidal import Trapezoidal

__all__ = ["RK4Shooting", "SUBSTEPS"]

SUBSTEPS = 4
"""RK4 steps per interval in the NLP: at 20 intervals of the paper's S/C capture (t_f 7.25 s,
steps of 90 ms) the plan's motion is its 1 ms replay's within 0.15 mm at contact; 2 steps
strayed 1.9-55 mm (docs/core_study.md)."""


class RK4Shooting(Trapezoidal):
    name = "shooting"
    integrates = True

    def defects(self, X: ca.MX, F: ca.MX, tf: ca.MX) -> ca.MX:  # noqa: ARG002 - no defects
        raise SettingsError("the shooting transcription has no collocation defects: its NLP integrates (ff_planner.ocp.stagewise)")

    def integral(self, g: ca.MX, tf: ca.MX) -> ca.MX:  # noqa: ARG002 - no quadrature
        raise SettingsError("the shooting transcription has no node quadrature: its NLP integrates (ff_planner.ocp.stagewise)")
