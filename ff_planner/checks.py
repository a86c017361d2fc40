"""What verification checks and how it reports (ff_planner.verify runs the checks): the
tolerances, one check's value and limit with what would fix it (Remedy), and the
verification of a plan (every check, written to the plan file's verification block).
Units: m, m/s, degrees, deg/s, N m, s as each tolerance's name says."""

from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

__all__ = ["VerifyTolerances", "Remedy", "Check", "Verification"]


@dataclass(frozen=True)
class VerifyTolerances:
    """What each check of ``verify_plan`` allows.

    The defaults are numerical-consistency tolerances (issue #8): 2 mm, 2 mm/s, 0.5 deg and
    0.05 deg/s at contact, for the solution's re-simulation and for the plan file's replay,
    the file replay within 1 mm of the solution's re-simulation all along the path, and no
    limit exceeded by more than 1e-6 of it, on the samples and along both re-simulations.
    Where a solution misses them (its polynomial does not follow the dynamics closely
    enough), ``PlanningService`` re-solves on more nodes before answering
    ``verification_failed``; where only the file replay misses them, it samples the solution
    more densely. ``gross()`` holds the earlier gates (3 cm, 1 cm/s, 2 deg, 0.5 deg/s,
    limits 1 %, and 3 cm along the file replay's path) for users who only want gross errors
    caught.
    """

    grasp_position_m: float = 0.002
    grasp_velocity_mps: float = 0.002
    file_replay_path_m: float = 0.001
    """Largest distance, at any step, between the grasp frame of the file replay and that of
    the solution's re-simulation, m: CONTRACTS.md's promise that a consumer interpolating the
    samples linearly reproduces the solution within 1 mm at the grasp frame."""
    approach_axis_deg: float = 0.5
    angular_rate_deg_s: float = 0.05
    momentum_relative: float = 1e-3
    """Allowed drift of |L|, and error of the initial pre-load, relative to max(|L_t|, 1 N m s)."""
    limit_relative: float = 1e-6
    """Allowed excess over a position/rate/torque limit on the plan's samples and along the
    re-simulation, relative to the limit (the NLP keeps 0.5 % inside them)."""
    min_clearance_m: float = 0.0
    max_step_s: float = 0.01
    collision_samples: int = 200
    """At least this many instants of the re-simulation are checked for collisions ..."""
    collision_period_s: float = 0.02
    """... and at most this far apart, s."""

    @classmethod
    def strict(cls) -> VerifyTolerances:
        """Issue #8's numerical-consistency tolerances: the defaults."""
        return cls()

    @classmethod
    def gross(cls) -> VerifyTolerances:
        """Gross-error gates only (see the class text)."""
        return cls(
            grasp_position_m=0.03,
            grasp_velocity_mps=0.01,
            file_replay_path_m=0.03,
            approach_axis_deg=2.0,
            angular_rate_deg_s=0.5,
            limit_relative=0.01,
        )

    def to_dict(self) -> dict[str, Any]:
        """The plan file's ``verification.tolerances``."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> VerifyTolerances:
        """Inverse of ``to_dict``: a field the file lacks (older files) takes its default, a
        field this version does not know (newer files) is ignored."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})


class Remedy(enum.Enum):
    """What can mend a failed check (``PlanningService.plan`` acts on it)."""

    NODES = "nodes"
    """The solution itself misses it (it does not re-simulate within the tolerance, or its
    interpolant overshoots a limit between nodes): step 2 again on more nodes."""
    SAMPLES = "samples"
    """Only the plan file's replay misses it (its torque samples interpolated linearly): denser
    samples of the same solution."""
    NONE = "none"
    """Neither (the momentum, the samples' own limits, a collision): the plan is not solved."""


@dataclass(frozen=True)
class Check:
    """One named check: ``value`` must not exceed ``tolerance`` (both in ``unit``), except for
    ``clearance``, which must not fall below it. ``remedy``: what can mend it when it fails."""

    name: str
    value: float
    tolerance: float
    unit: str
    passed: bool
    detail: str = ""
    remedy: Remedy = Remedy.NONE

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["remedy"] = self.remedy.value
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Check:
        value = data.get("value")
        return cls(
            name=str(data["name"]),
            value=math.nan if value is None else float(value),
            tolerance=float(data["tolerance"]),
            unit=str(data.get("unit", "")),
            passed=bool(data["passed"]),
            detail=str(data.get("detail", "")),
            remedy=Remedy(data.get("remedy", "none")) if data.get("remedy", "none") in {r.value for r in Remedy} else Remedy.NONE,
        )

    def describe(self) -> str:
        where = f", {self.detail}" if self.detail else ""
        bound = "at least" if self.name == "clearance" else "at most"
        return f"{self.name}: {self.value:.4g} {self.unit} ({bound} {self.tolerance:.4g}{where})"


@dataclass
class Verification:
    """The outcome of every check; ``failures`` names each failed one with its value."""

    passed: bool
    failures: list[str] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    final_position_error_m: float = math.nan
    final_velocity_error_mps: float = math.nan
    momentum_drift: float = math.nan
    """max_t |L(t) - L(0)|, N m s (re-simulation)."""
    linear_momentum_drift: float = math.nan
    min_clearance_m: float = math.nan
    closest_pair: str = ""
    limit_excess: dict[str, float] = field(default_factory=dict)
    """Largest excess over each limit kind as a fraction of the limit (<= 0 inside)."""
    tolerances: VerifyTolerances = field(default_factory=VerifyTolerances)

    def check(self, name: str) -> Check:
        """The check called ``name``; KeyError if it did not run."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def _add(
        self, name: str, value: float, tolerance: float, unit: str, *, detail: str = "", at_least: bool = False, remedy: Remedy = Remedy.NONE
    ) -> None:
        ok = value >= tolerance if at_least else value <= tolerance
        c = Check(name, float(value), float(tolerance), unit, bool(ok and math.isfinite(value)), detail, remedy)
        self.checks.append(c)
        if not c.passed:
            self.failures.append(c.describe())

    def to_dict(self) -> dict[str, Any]:
        """The plan file's ``verification`` block (the grasp errors go to ``final_errors``)."""
        return {
            "passed": self.passed,
            "failures": list(self.failures),
            "checks": [c.to_dict() for c in self.checks],
            "momentum_drift_nms": self.momentum_drift,
            "linear_momentum_drift_ns": self.linear_momentum_drift,
            "min_clearance_m": self.min_clearance_m,
            "closest_pair": self.closest_pair,
            "limit_excess": dict(self.limit_excess),
            "tolerances": self.tolerances.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], final_errors: dict[str, Any]) -> Verification:
        """Inverse of ``to_dict``, with the grasp errors from the plan file's ``final_errors``."""

        def num(value: Any) -> float:
            return math.nan if value is None else float(value)

        return cls(
            passed=bool(data.get("passed", False)),
            failures=list(data.get("failures", [])),
            checks=[Check.from_dict(c) for c in data.get("checks", [])],
            final_position_error_m=num(final_errors.get("position_m")),
            final_velocity_error_mps=num(final_errors.get("velocity_mps")),
            momentum_drift=num(data.get("momentum_drift_nms")),
            linear_momentum_drift=num(data.get("linear_momentum_drift_ns")),
            min_clearance_m=num(data.get("min_clearance_m")),
            closest_pair=str(data.get("closest_pair", "")),
            limit_excess={k: num(v) for k, v in data.get("limit_excess", {}).items()},
            tolerances=VerifyTolerances.from_dict(data.get("tolerances", {})),
        )
