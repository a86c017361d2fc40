"""The Plan result and the plan file (``"schema": "ff_planner.plan/1"``, see CONTRACTS.md).

SI units, radians, world = the inertial planning frame, quaternions (x, y, z, w). Time series
are sampled from the solution's own interpolant on a uniform grid with t[0] = 0, t[-1] = t_f.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ff_planner.target import TargetBody, TargetMotion, TargetState

__all__ = ["SCHEMA", "Plan", "write_plan", "read_plan"]

SCHEMA = "ff_planner.plan/1"


@dataclass
class Plan:
    """A planned capture approach with its verification. ``status`` is ``"solved"`` only if
    both solver steps converged and every check of ``ff_planner.verify`` passed."""

    status: str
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
    target: dict[str, Any]
    momentum: dict[str, Any]
    final_errors: dict[str, float]
    solve: dict[str, Any]
    delta_v: dict[str, float]
    verification: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def tf(self) -> float:
        return float(self.t[-1]) if len(self.t) else math.nan

    def target_motion(self) -> TargetMotion:
        """The target's torque-free motion from its state at t = 0 of the plan."""
        tg = self.target
        body = TargetBody(
            mass=tg["mass"],
            inertia=np.asarray(tg["inertia"]),
            shape=tg["shape"],
            size=tuple(tg["size"]),
            grasp_point_body=np.asarray(tg["grasp_point_body"]),
            approach_axis_body=np.asarray(tg["approach_axis_body"]),
        )
        state = TargetState(
            t=0.0,
            com_position=np.asarray(tg["com_position"]),
            com_velocity=np.asarray(tg["com_velocity"]),
            orientation=np.asarray(tg["orientation"]),
            angular_velocity=np.asarray(tg["angular_velocity"]),
        )
        return TargetMotion(body, state)

    def to_dict(self) -> dict[str, Any]:
        def arr(a: np.ndarray) -> Any:  # noqa: ANN401
            return np.asarray(a, dtype=float).tolist()

        def clean(d: dict[str, Any]) -> dict[str, Any]:
            return {k: (arr(v) if isinstance(v, np.ndarray) else v) for k, v in d.items()}

        return {
            "schema": SCHEMA,
            "status": self.status,
            "status_text": self.status_text,
            "scenario": self.scenario,
            "urdf": self.urdf,
            "root_joint": self.root_joint,
            "grasp_frame": self.grasp_frame,
            "joint_names": self.joint_names,
            "t": arr(self.t),
            "q_arm": arr(self.q_arm),
            "v_arm": arr(self.v_arm),
            "a_arm": arr(self.a_arm),
            "tau": arr(self.tau),
            "base_position": arr(self.base_position),
            "base_orientation": arr(self.base_orientation),
            "base_linear_velocity": arr(self.base_linear_velocity),
            "base_angular_velocity": arr(self.base_angular_velocity),
            "grasp_position": arr(self.grasp_position),
            "target": clean(self.target),
            "momentum": clean(self.momentum),
            "final_errors": self.final_errors,
            "solve": self.solve,
            "delta_v": self.delta_v,
            "verification": self.verification,
            "extra": clean(self.extra),
        }


def _finite(obj: Any) -> Any:  # noqa: ANN401
    """JSON has no NaN/inf: write them as null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj


def write_plan(plan: Plan, path: str | Path) -> Path:
    """Write the plan file (creating folders); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(_finite(plan.to_dict()), indent=1) + "\n")
    return p


def read_plan(path: str | Path) -> dict[str, Any]:
    """Read a plan file as a dictionary; checks the schema."""
    data = json.loads(Path(path).read_text())
    if data.get("schema") != SCHEMA:
        raise ValueError(f"{path}: schema is {data.get('schema')!r}, expected {SCHEMA!r}")
    return data
