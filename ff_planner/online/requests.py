"""Core requests from the node's parameters: the target body, the start time, the
``CaptureRequest`` of a live plan, the verification tolerances and the tracking settings.

Times are on the node's clock, s; positions and velocities in the inertial frame (the
``inertial_frame`` parameter), m and m/s; the parameters' angles in degrees, the request's in
radians."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from ff_planner.chaser_state import ChaserState, propagate
from ff_planner.model.robot import Chaser
from ff_planner.online.params import NodeConfig
from ff_planner.request import CaptureRequest, TargetEstimate
from ff_planner.target import TargetBody
from ff_planner.tracking import TrackingSettings
from ff_planner.verify import VerifyTolerances

__all__ = ["TargetOverrides", "target_body", "verify_tolerances", "start_time_s", "capture_request", "tracking_settings"]


class _Point(Protocol):
    x: float
    y: float
    z: float


class TargetOverrides(Protocol):
    """What a plan request or an action goal may override of the target (zero: not set)."""

    target_mass: float
    target_inertia: Sequence[float]
    grasp_point: _Point
    override_grasp_point: bool


def target_body(cfg: NodeConfig, request: TargetOverrides | None = None) -> TargetBody:
    """The target's body: the ``target.*`` parameters, with a validated request's (or goal's)
    overrides (a ``PlanRequest`` or ``PlanCapture.Goal``: mass, inertia and grasp point when set)."""
    mass = cfg["target.mass"]
    inertia = np.asarray(cfg["target.inertia"], dtype=float).reshape(3, 3)
    grasp = np.asarray(cfg["target.grasp_point_body"], dtype=float)
    if request is not None:
        if request.target_mass > 0:
            mass = request.target_mass
        if any(request.target_inertia):
            inertia = np.asarray(request.target_inertia, dtype=float).reshape(3, 3)
        g = request.grasp_point
        if request.override_grasp_point or any((g.x, g.y, g.z)):
            grasp = np.array([g.x, g.y, g.z])
    axis = np.asarray(cfg["target.approach_axis_body"], dtype=float)
    return TargetBody(
        mass=float(mass),
        inertia=inertia,
        shape=cfg["target.shape"],
        size=tuple(float(s) for s in cfg["target.size"]),
        grasp_point_body=grasp,
        approach_axis_body=axis / math.hypot(*axis),  # hypot: a huge (validated, finite) axis does not overflow
        feature_radius=float(cfg["target.feature_radius_m"]),
        grasp_match=cfg["target.grasp_match"],
        grasp_x_axis_body=np.asarray(cfg["target.grasp_x_axis_body"], dtype=float) if cfg["target.grasp_match"] == "full" else None,
    )


def verify_tolerances(cfg: NodeConfig) -> VerifyTolerances:
    """The contact tolerances of the ``verification.*`` parameters (the rest: the defaults)."""
    return dataclasses.replace(
        VerifyTolerances(),
        grasp_position_m=cfg["verification.grasp_position_m"],
        grasp_velocity_mps=cfg["verification.grasp_velocity_mps"],
        approach_axis_deg=cfg["verification.approach_axis_deg"],
        angular_rate_deg_s=cfg["verification.angular_rate_deg_s"],
    )


def start_time_s(estimate: TargetEstimate, cfg: NodeConfig, earliest_s: float, measured: ChaserState | None = None) -> float:
    """The manoeuvre start on the node's clock, s: the latest of the estimate's stamp plus
    ``start_delay_s``, ``earliest_s`` (the clock when the plan is begun plus the latency
    allowance, ``ff_planner.latency``) and the measured chaser state's stamp (the chaser is
    never propagated backwards in time; the target is propagated forward to the start)."""
    start = max(estimate.stamp_s + float(cfg["start_delay_s"]), float(earliest_s))
    return max(start, measured.stamp_s) if measured is not None else start


def capture_request(
    cfg: NodeConfig, chaser: Chaser, body: TargetBody, estimate: TargetEstimate, start_s: float, measured: ChaserState | None = None
) -> CaptureRequest:
    """A live request starting at clock time ``start_s`` (``start_time_s``): the target
    propagated there (torque-free), and the chaser either ``measured`` (propagated from its
    stamp to the start with the arm at its measured rates and the base on momentum
    conservation, ``ff_planner.chaser_state.propagate``; the plan conserves its momentum) or,
    if None, as the parameters assume it (the arm at rest, Eq. 12 pre-load)."""
    t_max = cfg["kinetic_energy_max_j"]
    if measured is not None:
        at_start = propagate(chaser, measured, start_s - measured.stamp_s)
        q0, v0 = at_start.q, at_start.v
    else:
        q0, v0 = chaser.configuration(np.radians(cfg["arm_initial_positions_deg"])), None
    return CaptureRequest(
        target_body=body,
        target_state=estimate.state_at_start(body, start_s - estimate.stamp_s),
        state_at_tf=False,
        q0=q0,
        v0=v0,
        tf_min_s=cfg["tf_min_s"],
        tf_max_s=cfg["tf_max_s"],
        tf_guess_s=float(np.clip(cfg["tf_guess_s"], cfg["tf_min_s"], cfg["tf_max_s"])) if cfg["tf_guess_s"] > 0 else None,
        kappa=(float(cfg["kappa"][0]), float(cfg["kappa"][1]), float(cfg["kappa"][2])),
        kinetic_energy_max_j=t_max if t_max > 0 else None,
        collision_margin_m=cfg["collision_margin_m"],
        mayer_omega_unit=cfg["mayer_omega_unit"],
        sample_period_s=cfg["sample_period_s"],
    )


def tracking_settings(cfg: NodeConfig) -> TrackingSettings:
    """The ``tracking.*`` parameters."""
    return TrackingSettings(tf_band_s=cfg["tracking.tf_band_s"], min_horizon_s=cfg["tracking.min_horizon_s"])
