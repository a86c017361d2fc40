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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ff_planner.errors import PlanFileError, RequestError
from ff_planner.fuel import DeltaV
from ff_planner.interpolation import hermite, uniform_times
from ff_planner.plan_records import (
    CaptureSummary,
    ChaserStart,
    FinalErrors,
    MomentumHistory,
    SolveStats,
    as_list,
    file_number,
    target_from_dict,
    target_to_dict,
)
from ff_planner.status import PlanStatus
from ff_planner.target import TargetMotion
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
            raise RequestError(f"tail: t0 = {t0} s is outside the plan's [{t[0]}, {t[-1]}) s")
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
        out.update({k: as_list(getattr(self, k)) for k in _SERIES})
        out.update(
            target=target_to_dict(self.target, self.tf),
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
            raise PlanFileError(f"{source}: schema is {data.get('schema')!r}, expected {SCHEMA!r}")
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
                target=target_from_dict(data["target"]),
                momentum=MomentumHistory.from_dict(data["momentum"]),
                final_errors=FinalErrors.from_dict(data["final_errors"]),
                solve=SolveStats.from_dict(data["solve"]),
                delta_v=DeltaV.from_dict(data["delta_v"]),
                verification=Verification.from_dict(data["verification"], data["final_errors"]),
                summary=CaptureSummary.from_dict(data["extra"]),
                diagnosis=list(data.get("diagnosis", [])),
                chaser_start=ChaserStart.from_dict(data["chaser_start"]) if "chaser_start" in data else None,
                # ``sample_period_s`` is the spacing of ``t``; older files lack both
                requested_sample_period_s=file_number(data.get("requested_sample_period_s")),
                start_offset_s=float(data.get("start_offset_s", 0.0)),
                window=dict(data["window"]) if isinstance(data.get("window"), dict) else None,
            )
        except KeyError as exc:
            raise PlanFileError(f"{source}: missing key {exc.args[0]!r}") from exc
        except (TypeError, ValueError) as exc:
            raise PlanFileError(f"{source}: invalid plan file: {exc}") from exc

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
        raise PlanFileError(f"{path}: cannot read the plan file: {exc}") from exc
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        found = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise PlanFileError(f"{path}: schema is {found!r}, expected {SCHEMA!r}")
    return data
