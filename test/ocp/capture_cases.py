"""Shared cases and helpers of the capture-OCP tests (once test_capture_ocp.py): the bundled
scenarios, the contact tolerances, a verified-plan assertion."""

from __future__ import annotations

import numpy as np

from ff_planner.paths import config_dir

SCENARIOS = config_dir() / "scenarios"


GRASP_POS_TOL = 0.002  # m (issue #8: numerical consistency)


GRASP_VEL_TOL = 0.002  # m/s


def _assert_verified(plan, pos_tol: float = GRASP_POS_TOL, vel_tol: float = GRASP_VEL_TOL, limit_tol: float = 1e-6) -> None:
    assert plan.status == "solved", plan.status_text
    v = plan.verification
    assert v.passed
    assert plan.final_errors.position_m <= pos_tol
    assert plan.final_errors.velocity_mps <= vel_tol
    assert v.momentum_drift <= 1e-3 * np.linalg.norm(plan.momentum.L_t)
    assert all(x <= limit_tol for x in v.limit_excess.values()), v.limit_excess  # samples and re-simulation
    assert v.min_clearance_m > 0
