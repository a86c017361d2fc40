"""The Plan result and the plan file (``"schema": "ff_planner.plan/1"``, see CONTRACTS.md).

SI units, radians, world = the inertial planning frame, quaternions (x, y, z, w). Time series
are sampled from the solution's own interpolant on a uniform grid with t[0] = 0, t[-1] = t_f,
``sample_period_s`` apart (written at the top level, with ``requested_sample_period_s``).
A ``Plan`` holds typed parts (the target's motion, the verification, Delta v, the solver
statistics); it becomes a dictionary only when written (``Plan.save``) and is rebuilt from
one by ``Plan.load``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ff_planner.errors import FFPlannerError
from ff_planner.fuel import DeltaV
from ff_planner.status import PlanStatus
from ff_planner.target import TargetBody, TargetMotion, TargetState
from ff_planner.verify import Verification

__all__ = [
    "SCHEMA",
    "Plan",
    "SolveStats",
    "MomentumHistory",
    "CaptureSummary",
    "FinalErrors",
    "ChaserStart",
    "write_plan",
    "json_safe",
    "read_plan",
    "hermite",
    "uniform_times",
]

SCHEMA = "ff_planner.plan/1"


def _arr(a: Any) -> Any:
    return np.asarray(a, dtype=float).tolist()


def _num(value: Any) -> float:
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
            step1_s=_num(data["step1_s"]),
            step2_s=_num(data["step2_s"]),
            total_s=_num(data["total_s"]),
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
        return {"L_b": _arr(self.L_b), "L_bm": _arr(self.L_bm), "L_p": _arr(self.L_p), "L_t": _arr(self.L_t)}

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
            "q0": _arr(self.q0),
            "v0": _arr(self.v0),
            "momentum": _arr(self.momentum),
            "preload_error": _arr(self.preload_error),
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
        return cls(_num(data.get("position_m")), _num(data.get("velocity_mps")), _num(data.get("plan_position_m")))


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
        out["peak_torque_nm"] = _arr(self.peak_torque_nm)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CaptureSummary:
        return cls(
            tf_s=_num(data["tf_s"]),
            L_b_tf_norm=_num(data["L_b_tf_norm"]),
            L_b_tf_ratio=_num(data["L_b_tf_ratio"]),
            eq6_satisfied=bool(data["eq6_satisfied"]),
            peak_torque_nm=np.asarray(data["peak_torque_nm"], dtype=float),
            kinetic_energy_tf_j=_num(data["kinetic_energy_tf_j"]),
            omega_b_tf_deg_s=_num(data["omega_b_tf_deg_s"]),
        )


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


def _target_to_dict(target: TargetMotion, tf: float) -> dict[str, Any]:
    body, st = target.body, target.state
    g_pos, g_vel, g_axis = target.grasp(tf)
    return {
        "mass": body.mass,
        "inertia": _arr(body.inertia),
        "shape": body.shape,
        "size": list(body.size),
        "com_position": _arr(st.com_position),
        "com_velocity": _arr(st.com_velocity),
        "orientation": _arr(st.orientation),
        "angular_velocity": _arr(st.angular_velocity),
        "grasp_point_body": _arr(body.grasp_point_body),
        "approach_axis_body": _arr(body.approach_axis_body),
        "feature_radius_m": body.feature_radius,
        "grasp_match": body.grasp_match,
        "grasp_x_axis_body": None if body.grasp_x_axis_body is None else _arr(body.grasp_x_axis_body),
        "grasp_position_tf": _arr(g_pos),
        "grasp_velocity_tf": _arr(g_vel),
        "grasp_axis_tf": _arr(g_axis),
    }


def _target_from_dict(tg: dict[str, Any]) -> TargetMotion:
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


_SERIES = (
    "t",
    "q_arm",
    "v_arm",
    "a_arm",
    "tau",
    "base_position",
    "base_orientation",
    "base_linear_velocity",
    "base_angular_velocity",
    "grasp_position",
)


@dataclass
class Plan:
    """A planned capture approach with its verification. ``status`` is ``SOLVED`` only if
    both solver steps converged and every check of ``ff_planner.verify`` passed."""

    status: PlanStatus
    status_text: str
    scenario: str
    urdf: str
    root_joint: str
    grasp_frame: str
    joint_names: list[str]
    t: np.ndarray
    q_arm: np.ndarray
    v_arm: np.ndarray
    tau: np.ndarray
    a_arm: np.ndarray
    base_position: np.ndarray
    base_orientation: np.ndarray
    base_linear_velocity: np.ndarray
    base_angular_velocity: np.ndarray
    grasp_position: np.ndarray
    """Grasp frame position along the plan, world (for plots and markers)."""
    target: TargetMotion
    """The target's motion, its state at t = 0 of the plan."""
    momentum: MomentumHistory
    final_errors: FinalErrors
    solve: SolveStats
    delta_v: DeltaV
    verification: Verification
    summary: CaptureSummary
    """Figures of merit (written as ``extra``)."""
    diagnosis: list[str] = field(default_factory=list)
    """On failure: named reasons (the solver's status, failed checks)."""
    chaser_start: ChaserStart | None = None
    """The chaser's start and the momentum the plan conserves (None in files written before
    it was recorded)."""
    requested_sample_period_s: float = math.nan
    """The request's ``sample_period_s``, s (NaN, written null, in files written before it
    was recorded). The samples are at most this far apart, closer where the file needed
    denser samples to replay (``PlanningService.plan``): see ``sample_period_s``."""
    start_offset_s: float = 0.0
    """Where the manoeuvre's start (t = 0 of the plan) falls, s after the request's state
    time: 0 unless a capture window was searched (``PlanningService.plan_window``). The
    plan's target and chaser states are at the start."""
    window: dict[str, Any] | None = None
    """The window search that found (or did not find) this plan: earliest start, horizon,
    the screened bands and the attempts (``ff_planner.window``); None when none ran."""
    solver_iterate: Any = field(default=None, repr=False, compare=False)
    """A cancelled plan's last step-2 iterate, a tuple (times [s], OCP states nx x K, torques nu x K),
    not converged and not in the plan file: a warm start for the same capture started a
    little later (``PlanningService.plan_window``); None otherwise."""

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED

    @property
    def stretched(self) -> bool:
        """Whether a window search found this plan as a stretched approach (a start within its
        horizon reaching a pass of the grasp point beyond it: ``WindowScreen.stretch_starts``)."""
        return bool((self.window or {}).get("stretched"))

    @property
    def sample_period_s(self) -> float:
        """The spacing of the samples, t_f / (n - 1), s (NaN for a single sample): the
        request's period or less (rounded to fit t_f, at least ``MIN_SAMPLES`` samples, or
        halved where the file would not replay at the request's)."""
        return float(self.t[-1] / (len(self.t) - 1)) if len(self.t) > 1 else math.nan

    @property
    def tf(self) -> float:
        return float(self.t[-1]) if len(self.t) else math.nan

    def arm_at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q_arm, v_arm, a_arm, tau) at ``times`` (rows): positions and rates by cubic Hermite
        interpolation of the samples with their derivatives, accelerations and torques linearly
        (as the plan file's consumers read torques)."""
        q = hermite(self.t, self.q_arm, self.v_arm, times)
        v = hermite(self.t, self.v_arm, self.a_arm, times)
        a = np.array([np.interp(times, self.t, col) for col in self.a_arm.T]).T
        tau = np.array([np.interp(times, self.t, col) for col in self.tau.T]).T
        return q, v, a, tau

    def tail(self, t0: float) -> Plan:
        """The plan from its time ``t0`` on, re-timed to start at 0 (a warm start for a plan
        that joins this one at t0). The first sample is interpolated: the arm by
        ``arm_at``, the other series linearly (quaternions re-normalised); the target's
        motion is re-timed with it."""
        t = np.asarray(self.t, dtype=float)
        if not (t[0] <= t0 < t[-1]):
            raise FFPlannerError(f"tail: t0 = {t0} s is outside the plan's [{t[0]}, {t[-1]}) s")
        keep = t > t0 + 1e-12
        times = np.concatenate([[t0], t[keep]])

        def lin(y: np.ndarray) -> np.ndarray:
            y = np.asarray(y, dtype=float)
            first = np.array([np.interp(t0, t, col) for col in y.T])
            return np.vstack([first, y[keep]])

        q, v, a, tau = self.arm_at(np.array([t0]))
        quat = lin(self.base_orientation)
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        m = self.momentum
        return dataclasses.replace(
            self,
            t=times - t0,
            q_arm=np.vstack([q, self.q_arm[keep]]),
            v_arm=np.vstack([v, self.v_arm[keep]]),
            a_arm=np.vstack([a, self.a_arm[keep]]),
            tau=np.vstack([tau, self.tau[keep]]),
            base_position=lin(self.base_position),
            base_orientation=quat,
            base_linear_velocity=lin(self.base_linear_velocity),
            base_angular_velocity=lin(self.base_angular_velocity),
            grasp_position=lin(self.grasp_position),
            target=self.target.retimed(t0),
            momentum=MomentumHistory(lin(m.L_b), lin(m.L_bm), lin(m.L_p), m.L_t),
        )

    # -- the plan file ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The plan file's content (``ff_planner.plan/1``)."""
        out: dict[str, Any] = {
            "schema": SCHEMA,
            "status": str(self.status),
            "status_text": self.status_text,
            "scenario": self.scenario,
            "urdf": self.urdf,
            "root_joint": self.root_joint,
            "grasp_frame": self.grasp_frame,
            "joint_names": list(self.joint_names),
            "sample_period_s": self.sample_period_s,
            "requested_sample_period_s": self.requested_sample_period_s,
            "start_offset_s": self.start_offset_s,
        }
        out.update({k: _arr(getattr(self, k)) for k in _SERIES})
        out.update(
            target=_target_to_dict(self.target, self.tf),
            momentum=self.momentum.to_dict(),
            final_errors=self.final_errors.to_dict(),
            solve=self.solve.to_dict(),
            delta_v=self.delta_v.to_dict(),
            verification=self.verification.to_dict(),
            extra=self.summary.to_dict(),
        )
        if self.chaser_start is not None:
            out["chaser_start"] = self.chaser_start.to_dict()
        if self.diagnosis:
            out["diagnosis"] = list(self.diagnosis)
        if self.window is not None:
            out["window"] = self.window
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<plan>") -> Plan:
        """A Plan from a plan file's content; raises FFPlannerError naming a missing or bad key."""
        if data.get("schema") != SCHEMA:
            raise FFPlannerError(f"{source}: schema is {data.get('schema')!r}, expected {SCHEMA!r}")
        try:
            return cls(
                status=PlanStatus(data["status"]),
                status_text=str(data.get("status_text", "")),
                scenario=str(data["scenario"]),
                urdf=str(data["urdf"]),
                root_joint=str(data["root_joint"]),
                grasp_frame=str(data["grasp_frame"]),
                joint_names=list(data["joint_names"]),
                **{k: np.asarray(data[k], dtype=float) for k in _SERIES},
                target=_target_from_dict(data["target"]),
                momentum=MomentumHistory.from_dict(data["momentum"]),
                final_errors=FinalErrors.from_dict(data["final_errors"]),
                solve=SolveStats.from_dict(data["solve"]),
                delta_v=DeltaV.from_dict(data["delta_v"]),
                verification=Verification.from_dict(data["verification"], data["final_errors"]),
                summary=CaptureSummary.from_dict(data["extra"]),
                diagnosis=list(data.get("diagnosis", [])),
                chaser_start=ChaserStart.from_dict(data["chaser_start"]) if "chaser_start" in data else None,
                # ``sample_period_s`` is the spacing of ``t``; older files lack both
                requested_sample_period_s=_num(data.get("requested_sample_period_s")),
                start_offset_s=float(data.get("start_offset_s", 0.0)),
                window=dict(data["window"]) if isinstance(data.get("window"), dict) else None,
            )
        except KeyError as exc:
            raise FFPlannerError(f"{source}: missing key {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise FFPlannerError(f"{source}: invalid plan file: {exc}") from exc

    def save(self, path: str | Path) -> Path:
        """Write the plan file (creating folders); NaN and inf are written as null."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(json_safe(self.to_dict()), indent=1) + "\n")
        return p

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read a plan file written by ``save``."""
        return cls.from_dict(read_plan(path), str(path))


def json_safe(obj: Any) -> Any:
    """JSON has no NaN/inf: write them as null (in nested dicts and lists)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [json_safe(v) for v in obj]
    return obj


def write_plan(plan: Plan, path: str | Path) -> Path:
    """Write the plan file (creating folders); returns the path. Same as ``plan.save``."""
    return plan.save(path)


def read_plan(path: str | Path) -> dict[str, Any]:
    """Read a plan file as a dictionary; checks the schema."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise FFPlannerError(f"{path}: cannot read the plan file: {exc}") from exc
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        found = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise FFPlannerError(f"{path}: schema is {found!r}, expected {SCHEMA!r}")
    return data
