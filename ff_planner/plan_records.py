"""The typed parts of a Plan (ff_planner.plan) and their plan-file form: the solver's
statistics, the momentum history, the chaser's start, the final errors, the summary figures,
the target's motion as written. SI units, radians, world = the inertial planning frame."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ff_planner.target import TargetBody, TargetMotion, TargetState

__all__ = [
    "SolveStats",
    "MomentumHistory",
    "ChaserStart",
    "FinalErrors",
    "CaptureSummary",
    "as_list",
    "file_number",
    "target_to_dict",
    "target_from_dict",
]


def as_list(a: Any) -> Any:
    """An array as nested lists of floats (JSON)."""
    return np.asarray(a, dtype=float).tolist()


def file_number(value: Any) -> float:
    """A float from a plan file value (JSON null stands for NaN)."""
    return math.nan if value is None else float(value)


@dataclass(frozen=True)
class SolveStats:
    """Solver statistics (the plan file's ``solve`` block); times in s."""

    method: str
    nodes: int
    step1_method: str
    step1_nodes: int
    step1_s: float
    step2_s: float
    total_s: float
    iterations: int
    step1_iterations: int
    step2_iterations: int
    step1_status: str
    step2_status: str
    warm_started: bool = False
    refinements: tuple[int, ...] = ()
    """Node counts of step 2 before the last, when the plan was refined (see
    ``PlanningService.plan``); their solve times and iterations are included above."""
    tf_guesses: tuple[float, ...] = ()
    """Step 1's t_f guesses, s: the request's ``tf_guess_s`` or the geometric mean of its
    bounds, then more where IPOPT reported infeasibility (empty after a warm start)."""
    control_smoothing: float = 0.0
    """Step 2's torque-rate penalty eps (``PlannerSettings.control_smoothing``)."""
    clearance_hessian: str = "exact"
    """``PlannerSettings.clearance_hessian`` of the final step."""
    clearance_rows: str = "pairs"
    """``PlannerSettings.clearance_rows`` of the final step."""
    step1_clearance_rows: str = "pairs"
    """``PlannerSettings.step1_clearance_rows`` (files written before it existed: ``pairs``,
    what step 1 then used; empty after a warm start)."""

    @property
    def solve_s(self) -> float:
        """Wall time of the solver steps that ran, s."""
        return sum(v for v in (self.step1_s, self.step2_s) if math.isfinite(v))

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["refinements"] = list(self.refinements)
        out["tf_guesses"] = list(self.tf_guesses)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SolveStats:
        return cls(
            method=str(data["method"]),
            nodes=int(data["nodes"]),
            step1_method=str(data["step1_method"]),
            step1_nodes=int(data["step1_nodes"]),
            step1_s=file_number(data["step1_s"]),
            step2_s=file_number(data["step2_s"]),
            total_s=file_number(data["total_s"]),
            iterations=int(data["iterations"]),
            step1_iterations=int(data["step1_iterations"]),
            step2_iterations=int(data["step2_iterations"]),
            step1_status=str(data["step1_status"]),
            step2_status=str(data["step2_status"]),
            warm_started=bool(data.get("warm_started", False)),
            refinements=tuple(int(n) for n in data.get("refinements", ())),
            tf_guesses=tuple(float(g) for g in data.get("tf_guesses", ())),
            control_smoothing=float(data.get("control_smoothing", 0.0)),
            clearance_hessian=str(data.get("clearance_hessian", "exact")),
            clearance_rows=str(data.get("clearance_rows", "pairs")),
            step1_clearance_rows=str(data.get("step1_clearance_rows", "pairs")),
        )


@dataclass(frozen=True)
class MomentumHistory:
    """Eq. 4-5 along the plan: L_b, L_bm, L_p (rows = samples) and L_t; N m s, world, about
    the inertial origin."""

    L_b: np.ndarray
    L_bm: np.ndarray
    L_p: np.ndarray
    L_t: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {"L_b": as_list(self.L_b), "L_bm": as_list(self.L_bm), "L_p": as_list(self.L_p), "L_t": as_list(self.L_t)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MomentumHistory:
        return cls(*(np.asarray(data[k], dtype=float) for k in ("L_b", "L_bm", "L_p", "L_t")))


@dataclass(frozen=True)
class ChaserStart:
    """The chaser's state at t = 0 of the plan and the momentum the plan conserves.

    ``source``: ``assumed`` (the paper's chaser: arm at rest, base pre-loaded by Eq. 12) or
    ``measured`` (the request's state, e.g. the measured one propagated to the start).
    ``momentum``: h = (P, L) = A(q0) v0, world, about the inertial origin (N s, N m s).
    ``preload_error``: h - (0, -L_t), the part of the momentum the pre-load did not get right,
    on the components the root joint moves in (others are 0)."""

    source: str
    q0: np.ndarray
    v0: np.ndarray
    momentum: np.ndarray
    preload_error: np.ndarray

    @property
    def preload_error_ratio(self) -> float:
        """|L - (-L_t)| / |L_t| (NaN without a target momentum)."""
        return math.nan if not math.isfinite(self._lt_norm) or self._lt_norm == 0 else float(np.linalg.norm(self.preload_error[3:]) / self._lt_norm)

    @property
    def _lt_norm(self) -> float:
        return float(np.linalg.norm(self.momentum[3:] - self.preload_error[3:]))

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "q0": as_list(self.q0),
            "v0": as_list(self.v0),
            "momentum": as_list(self.momentum),
            "preload_error": as_list(self.preload_error),
            "preload_error_ratio": self.preload_error_ratio,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ChaserStart:
        return cls(str(data["source"]), *(np.asarray(data[k], dtype=float) for k in ("q0", "v0", "momentum", "preload_error")))


@dataclass(frozen=True)
class FinalErrors:
    """Grasp frame against the grasp point at t_f: re-simulated position (m) and velocity
    (m/s) errors, and the solution's own position error (m)."""

    position_m: float
    velocity_mps: float
    plan_position_m: float

    def to_dict(self) -> dict[str, float]:
        return {"position_m": self.position_m, "velocity_mps": self.velocity_mps, "plan_position_m": self.plan_position_m}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FinalErrors:
        return cls(file_number(data.get("position_m")), file_number(data.get("velocity_mps")), file_number(data.get("plan_position_m")))


@dataclass(frozen=True)
class CaptureSummary:
    """The capture's figures of merit (the plan file's ``extra`` block)."""

    tf_s: float
    L_b_tf_norm: float
    """|L_b(t_f)|, N m s."""
    L_b_tf_ratio: float
    """|L_b(t_f)| / |L_t| (NaN for a target at rest)."""
    eq6_satisfied: bool
    peak_torque_nm: np.ndarray
    """Largest |tau| of each joint, N m."""
    kinetic_energy_tf_j: float
    omega_b_tf_deg_s: float
    """|w_b(t_f)|, deg/s."""

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["peak_torque_nm"] = as_list(self.peak_torque_nm)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CaptureSummary:
        return cls(
            tf_s=file_number(data["tf_s"]),
            L_b_tf_norm=file_number(data["L_b_tf_norm"]),
            L_b_tf_ratio=file_number(data["L_b_tf_ratio"]),
            eq6_satisfied=bool(data["eq6_satisfied"]),
            peak_torque_nm=np.asarray(data["peak_torque_nm"], dtype=float),
            kinetic_energy_tf_j=file_number(data["kinetic_energy_tf_j"]),
            omega_b_tf_deg_s=file_number(data["omega_b_tf_deg_s"]),
        )


def target_to_dict(target: TargetMotion, tf: float) -> dict[str, Any]:
    """The plan file's ``target`` block: the body, its state at t = 0 and the grasp feature at t_f."""
    body, st = target.body, target.state
    g_pos, g_vel, g_axis = target.grasp(tf)
    return {
        "mass": body.mass,
        "inertia": as_list(body.inertia),
        "shape": body.shape,
        "size": list(body.size),
        "com_position": as_list(st.com_position),
        "com_velocity": as_list(st.com_velocity),
        "orientation": as_list(st.orientation),
        "angular_velocity": as_list(st.angular_velocity),
        "grasp_point_body": as_list(body.grasp_point_body),
        "approach_axis_body": as_list(body.approach_axis_body),
        "feature_radius_m": body.feature_radius,
        "grasp_match": body.grasp_match,
        "grasp_x_axis_body": None if body.grasp_x_axis_body is None else as_list(body.grasp_x_axis_body),
        "grasp_position_tf": as_list(g_pos),
        "grasp_velocity_tf": as_list(g_vel),
        "grasp_axis_tf": as_list(g_axis),
    }


def target_from_dict(tg: dict[str, Any]) -> TargetMotion:
    """The target's motion from a plan file's ``target`` block."""
    body = TargetBody(
        mass=float(tg["mass"]),
        inertia=np.asarray(tg["inertia"], dtype=float),
        shape=tg["shape"],
        size=tuple(float(s) for s in tg["size"]),
        grasp_point_body=np.asarray(tg["grasp_point_body"], dtype=float),
        approach_axis_body=np.asarray(tg["approach_axis_body"], dtype=float),
        feature_radius=float(tg.get("feature_radius_m", 0.0)),
        grasp_match=tg.get("grasp_match", "axis"),
        grasp_x_axis_body=None if tg.get("grasp_x_axis_body") is None else np.asarray(tg["grasp_x_axis_body"], dtype=float),
    )
    state = TargetState(
        t=0.0,
        com_position=np.asarray(tg["com_position"], dtype=float),
        com_velocity=np.asarray(tg["com_velocity"], dtype=float),
        orientation=np.asarray(tg["orientation"], dtype=float),
        angular_velocity=np.asarray(tg["angular_velocity"], dtype=float),
    )
    return TargetMotion(body, state)
