"""The node's parameters, without ROS: declarations with descriptions and ranges, validation
of a batch of changes (reasons in the refusal), and an immutable snapshot the worker plans
with. ``ff_planner.ros.params`` makes rclpy descriptors of them.

Defaults come from ``config/ff_planner.yaml`` (one source for the file and the node). A
change is validated in the set-parameters callback, applied by rclpy only if the whole batch
is valid, and picked up by the worker at the start of its next plan (never mid-solve).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from ff_planner.errors import ConfigError
from ff_planner.online.param_aliases import DEPRECATED, REMOVED_IN, Alias, alias_conflict, with_aliases
from ff_planner.paths import config_dir, resolve_repo_path
from ff_planner.request_schema import REQUEST_FIELDS
from ff_planner.request_schema import check as check_field
from ff_planner.request_schema import field as request_field
from ff_planner.settings import METHODS
from ff_planner.target import inertia_problem

__all__ = [
    "SPECS",
    "DEPRECATED_SPECS",
    "ALL_SPECS",
    "ParamSpec",
    "NodeConfig",
    "defaults",
    "validate_changes",
    "markdown_table",
    "STRUCTURAL",
    "ZERO_IS_UNSET",
    "scenario_parameters",
    "TABLE_BEGIN",
    "TABLE_END",
]


def _bounds(name: str) -> tuple[float, float]:
    """(lo, hi) of a request field (``ff_planner.request_schema``: the scenario reader, the CLI
    and ``CaptureRequest.checked`` refuse the same values)."""
    f = request_field(name)
    return f.lo, f.hi


_FIELD_OF_PARAM = {f.node_param: f.name for f in REQUEST_FIELDS if f.node_param}
"""Node parameter -> request field (``ff_planner.request_schema``), whose refusal text it uses
(an array parameter's, e.g. ``kappa``: each element's)."""
_FIELD_OF_PARAM |= {a.old: _FIELD_OF_PARAM[a.new] for a in DEPRECATED if a.new in _FIELD_OF_PARAM}


ZERO_IS_UNSET = ("kinetic_energy_max_j", "tf_guess_s")
"""Parameters whose 0 stands for the request field's None (no bound; the default guess): a
parameter cannot be null."""

STRUCTURAL = ("grasp_frame", "collocation_method", "nodes", "step1_nodes")
"""Parameters that change the NLP's structure: the worker builds the new NLP once."""


@dataclass(frozen=True)
class ParamSpec:
    name: str
    kind: Literal["double", "int", "bool", "string", "double[]"]
    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = False
    """Changeable only while the node is unconfigured (lifecycle): what configure loads."""
    choices: tuple[str, ...] = ()
    length: int | None = None


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("autostart", "bool", "configure and activate at start-up (false: wait for a lifecycle manager)", read_only=True),
    ParamSpec("robot_description_path", "string", "chaser URDF file (absolute, or relative to the repository / share/ff_planner)", read_only=True),
    ParamSpec("root_joint", "string", "root joint of the free-floating base", read_only=True, choices=("planar", "free_flyer")),
    ParamSpec(
        "scenario_file",
        "string",
        "a scenario YAML (as for ff-planner plan) whose target and problem sections replace the target.* and problem "
        "parameters at configure (empty: none; relative: to the repository / share/ff_planner)",
        read_only=True,
    ),
    ParamSpec("grasp_frame", "string", "chaser frame that grasps (changing it rebuilds the NLP)"),
    ParamSpec("inertial_frame", "string", "frame id of the inertial planning frame; the chaser base is at its origin at t_0"),
    ParamSpec(
        "chaser_state_source",
        "string",
        "measured: plan from joint_states and chaser/odometry (refused without a fresh state); assumed: the arm at "
        "arm_initial_positions_deg, at rest, the base at the inertial origin pre-loaded with -L_t (Eq. 12)",
        choices=("measured", "assumed"),
    ),
    ParamSpec("max_chaser_state_age_s", "double", "joint_states and chaser/odometry older than this (node clock) are refused, s", 0.0, 3600.0),
    ParamSpec("arm_initial_positions_deg", "double[]", "assumed chaser: arm joint angles at t_0 (arm at rest), deg, URDF order"),
    ParamSpec(
        "kappa",
        "double[]",
        "Eq. 9 weights [kappa1, kappa2, kappa3] of |w_b(t_f)|, the integral of dphi^T dphi and the integral of tau^T tau",
        *_bounds("kappa"),
        length=3,
    ),
    ParamSpec("mayer_omega_unit", "string", "unit of |w_b(t_f)| in the Mayer term", choices=("deg/s", "rad/s")),
    ParamSpec(
        "collocation_method",
        "string",
        'step-2 method (changing it rebuilds the NLP; shooting: planar chasers, see docs/planning.md, "The shooting method")',
        choices=METHODS,
    ),
    ParamSpec("nodes", "int", "step-2 collocation nodes (changing it rebuilds the NLP)", *_bounds("nodes")),
    ParamSpec("step1_nodes", "int", "step-1 trapezoidal nodes (changing it rebuilds the NLP)", *_bounds("step1_nodes")),
    ParamSpec("tf_min_s", "double", "lower bound of the manoeuvre time t_f, s", *_bounds("tf_min_s")),
    ParamSpec("tf_max_s", "double", "upper bound of the manoeuvre time t_f, s", *_bounds("tf_max_s")),
    ParamSpec(
        "tf_guess_s",
        "double",
        "the cold pipeline's first t_f guess, clipped into the t_f bounds, and the t_f beyond which the window screen calls a "
        'start "early", s (0: sqrt(tf_min_s x tf_max_s))',
        0.0,
        3600.0,
    ),
    ParamSpec("collision_margin_m", "double", "clearance kept between bodies in the NLP, m", *_bounds("collision_margin_m")),
    ParamSpec("kinetic_energy_max_j", "double", "bound on the chaser's kinetic energy at t_f, J (0: none)", *_bounds("kinetic_energy_max_j")),
    ParamSpec("solver_time_limit_s", "double", "wall-time limit of both solver steps, s (then TIMEOUT)", 0.1, 3600.0),
    ParamSpec(
        "max_refined_nodes",
        "int",
        "a solution that does not verify is solved again on 1.5 x the nodes up to this many (at most nodes: no refinement)",
        4,
        200,
    ),
    ParamSpec("plan_on_estimate", "bool", "plan on target/odometry estimates (else only on requests)"),
    ParamSpec("min_replan_period_s", "double", "at most one estimate-triggered plan per this period, s", 0.0, 3600.0),
    ParamSpec("warm_start", "bool", "plan an estimate from the last solved plan (step 2 only; cold if that fails)"),
    ParamSpec("max_estimate_age_s", "double", "estimates older than this (node clock) are refused, s", 0.0, 3600.0),
    ParamSpec("max_spin_rate_deg_s", "double", "estimates spinning faster are refused as implausible, deg/s", 0.0, 360.0),
    ParamSpec("max_target_distance_m", "double", "estimates of a target farther from the inertial origin are refused as implausible, m", 0.0, 1e6),
    ParamSpec("max_target_speed_mps", "double", "estimates of a target moving faster are refused as implausible, m/s", 0.0, 1e4),
    ParamSpec(
        "start_delay_s",
        "double",
        "the manoeuvre starts no earlier than the estimate's stamp + this, s (the target is propagated to the start)",
        0.0,
        600.0,
    ),
    ParamSpec(
        "latency_allowance_s",
        "double",
        "a plan starts at least this long after it is begun (node clock), so it is published before it starts, s",
        0.0,
        600.0,
    ),
    ParamSpec(
        "learn_latency_allowance",
        "bool",
        "raise the latency allowance to 1.25 x the longest of the last 5 solved plans' durations (begun -> ready) when longer, "
        "up to max_latency_allowance_s",
    ),
    ParamSpec(
        "max_latency_allowance_s",
        "double",
        "the learnt latency allowance never exceeds this, s (the floor latency_allowance_s still holds)",
        0.0,
        600.0,
    ),
    ParamSpec(
        "capture_window_s",
        "double",
        "plan the earliest capture start at which the grasp point is in reach, searched this long after the earliest "
        "admissible start (now + latency allowance) and at most one target revolution (a trajectory starts at most one "
        "revolution after its estimate); 0: plan for that start only, s",
        0.0,
        600.0,
    ),
    ParamSpec(
        "stretch_tf_max_s",
        "double",
        "the t_f bound of a stretched approach: when the grasp point's next pass lies beyond the capture window, an approach "
        "started within it may take this long to reach it (at most tf_max_s: the short approaches' bound), s",
        0.0,
        3600.0,
    ),
    ParamSpec(
        "tracking_rate_hz",
        "double",
        "while a published trajectory executes, re-plan from estimates at this rate, joining it (0: off; needs the measured chaser)",
        0.0,
        20.0,
    ),
    ParamSpec("tracking.tf_band_s", "double", "tracking: a re-plan may move the contact time by at most this much, s", 0.0, 60.0),
    ParamSpec("tracking.min_horizon_s", "double", "tracking: no re-plan joins later than this before contact, s", 0.05, 600.0),
    ParamSpec(
        "output_dir",
        "string",
        "if set, each plan is also written there as plan.json and plan.png (relative: to the source tree, or the working directory when installed)",
    ),
    ParamSpec("sample_period_s", "double", "largest spacing of a plan's samples (plan file, momentum diagnostics), s", *_bounds("sample_period_s")),
    ParamSpec(
        "trajectory_include_effort",
        "bool",
        "put the planned torques in the JointTrajectory's effort (for an effort command interface; a position or velocity "
        "joint_trajectory_controller rejects trajectories with effort)",
    ),
    ParamSpec(
        "execute",
        "bool",
        "also send each published trajectory to the controller on execute_topic (false: ~/joint_trajectory only, nothing moves)",
    ),
    ParamSpec("execute_topic", "string", "the joint_trajectory_controller's trajectory topic, used when execute is true", read_only=True),
    ParamSpec("trajectory_point_period_s", "double", "spacing of the published JointTrajectory's points, s", 0.001, 1.0),
    ParamSpec("verification.grasp_position_m", "double", "largest re-simulated grasp position error at contact, m", 1e-12, 1.0),
    ParamSpec("verification.grasp_velocity_mps", "double", "largest re-simulated grasp velocity error at contact, m/s", 1e-12, 1.0),
    ParamSpec("verification.approach_axis_deg", "double", "largest re-simulated approach-axis error at contact, deg", 1e-12, 90.0),
    ParamSpec("verification.angular_rate_deg_s", "double", "largest re-simulated angular-rate error at contact, deg/s", 1e-12, 90.0),
    ParamSpec("target.mass", "double", "target mass, kg", *_bounds("mass")),
    ParamSpec("target.inertia", "double[]", "target inertia about its centre of mass, body frame, row-major, kg m^2", length=9),
    ParamSpec("target.grasp_point_body", "double[]", "grasp point, target body frame, m", length=3),
    ParamSpec("target.approach_axis_body", "double[]", "approach direction into the target, body frame", length=3),
    ParamSpec(
        "target.grasp_match",
        "string",
        "axis: the tool meets the approach axis (roll free); full: also its +x on target.grasp_x_axis_body (SE(3), 3D chaser only)",
        choices=("axis", "full"),
    ),
    ParamSpec(
        "target.grasp_x_axis_body",
        "double[]",
        "for grasp_match full: the tool's +x at contact, body frame, perpendicular to the approach axis",
        length=3,
    ),
    ParamSpec(
        "target.feature_radius_m",
        "double",
        "grasp feature (nozzle) radius: a cylinder from the grasp point inward, m (0: none)",
        *_bounds("feature_radius_m"),
    ),
    ParamSpec("target.shape", "string", "target body shape for collisions", choices=("box", "cylinder")),
    ParamSpec("target.size", "double[]", "box edges [x, y, z] or cylinder [radius, length] (axis body y), m"),
)


def _deprecated_spec(alias: Alias) -> ParamSpec:
    spec = next(s for s in SPECS if s.name == alias.new)
    whole = alias.index is None
    return ParamSpec(
        alias.old,
        spec.kind if whole else "double",
        f"deprecated (removed in {REMOVED_IN}): {alias.target}",
        spec.lo,
        spec.hi,
        read_only=spec.read_only,
        choices=spec.choices,
        length=spec.length if whole else None,
    )


DEPRECATED_SPECS: tuple[ParamSpec, ...] = tuple(_deprecated_spec(a) for a in DEPRECATED)
"""The old names (``param_aliases``): declared so that a parameter file, ``ros2 param set``
and ``ros2 param get`` still take them for one release; the planner reads only ``SPECS``."""
ALL_SPECS = SPECS + DEPRECATED_SPECS
_BY_NAME = {s.name: s for s in ALL_SPECS}


def _flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in tree.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def defaults(path: Path | None = None) -> dict[str, Any]:
    """The default parameter values, from ``config/ff_planner.yaml``."""
    p = path or config_dir() / "ff_planner.yaml"
    tree = yaml.safe_load(p.read_text())["ff_planner"]["ros__parameters"]
    values = _flatten(tree)
    missing = {s.name for s in SPECS} - set(values)
    if missing:
        raise ConfigError(f"{p}: no default for parameters {sorted(missing)}")
    for spec in SPECS:
        if spec.kind == "double":
            values[spec.name] = float(values[spec.name])
        elif spec.kind == "double[]":
            values[spec.name] = [float(x) for x in values[spec.name]]
    return with_aliases(values, values)  # the deprecated names read as their new ones


def scenario_parameters(scenario: Any) -> dict[str, Any]:
    """The node parameters a scenario's ``target`` and ``problem`` sections set (a
    ``ff_planner.scenario.Scenario``; the chaser section is the node's own parameters'):
    the same names a scenario file and the node give one request field, mapped once here."""
    body, problem = scenario.target.body, scenario.problem
    if problem.momentum_condition != "eq6":
        condition = problem.momentum_condition
        raise ConfigError(f"{scenario.source}: problem.momentum_condition: {condition!r} has no node parameter (the node imposes Eq. 6)")
    out: dict[str, Any] = {
        "target.mass": float(body.mass),
        "target.inertia": [float(v) for v in np.asarray(body.inertia, dtype=float).ravel()],
        "target.grasp_point_body": [float(v) for v in body.grasp_point_body],
        "target.approach_axis_body": [float(v) for v in body.approach_axis_body],
        "target.grasp_match": str(body.grasp_match),
        "target.feature_radius_m": float(body.feature_radius),
        "target.shape": str(body.shape),
        "target.size": [float(v) for v in body.size],
        "tf_min_s": float(problem.tf_min_s),
        "tf_max_s": float(problem.tf_max_s),
        "tf_guess_s": 0.0 if problem.tf_guess_s is None else float(problem.tf_guess_s),
        "nodes": int(problem.nodes),
        "step1_nodes": int(problem.step1_nodes),
        "kappa": [float(k) for k in problem.kappa],
        "kinetic_energy_max_j": 0.0 if problem.kinetic_energy_max_j is None else float(problem.kinetic_energy_max_j),
        "collision_margin_m": float(problem.collision_margin_m),
        "mayer_omega_unit": str(problem.mayer_omega_unit),
        "sample_period_s": float(problem.sample_period_s),
    }
    if body.grasp_x_axis_body is not None:
        out["target.grasp_x_axis_body"] = [float(v) for v in body.grasp_x_axis_body]
    return out


TABLE_BEGIN = "<!-- the node's parameters: generated from ff_planner.online.params.SPECS by tools/param_table.py; edit SPECS, not this -->"
TABLE_END = "<!-- end of the generated parameter table -->"


def markdown_table(path: Path | None = None) -> str:
    """The parameter table of docs/ros.md (between ``TABLE_BEGIN`` and ``TABLE_END``): name,
    type, default (``defaults(path)``), range or choices (and "only while unconfigured"),
    description, from ``SPECS``: one source, so the documentation cannot drift from the code."""
    values = defaults(path)
    lines = ["| parameter | type | default | range / choices | description |", "|---|---|---|---|---|"]
    for spec in SPECS:
        if spec.choices:
            bounds = ", ".join(spec.choices)
        elif spec.lo is not None and spec.hi is not None:
            bounds = f"{spec.length} numbers, each in [{spec.lo:g}, {spec.hi:g}]" if spec.length else f"[{spec.lo:g}, {spec.hi:g}]"
        elif spec.length:
            bounds = f"{spec.length} numbers"
        else:
            bounds = ""
        if spec.read_only:
            bounds = f"{bounds}; only while unconfigured" if bounds else "only while unconfigured"
        cells = [f"`{spec.name}`", spec.kind, f"`{values.get(spec.name, '')}`", bounds, spec.description.replace("|", "\\|")]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Deprecated names, still accepted (with a warning) until release {REMOVED_IN}; setting either name sets both:",
        "",
        "| deprecated | use |",
        "|---|---|",
        *(f"| `{a.old}` | `{a.target}` |" for a in DEPRECATED),
    ]
    return "\n".join([TABLE_BEGIN, *lines, TABLE_END])


def validate_changes(
    current: dict[str, Any], changes: dict[str, Any], *, n_arm: int | None, frames: set[str] | None, frozen: bool = True
) -> str | None:
    """Reason the batch ``changes`` must be refused, or None if it is valid.

    Checks each value (type, finiteness, range, choices, length) and the batch as a whole
    against the current values (t_f bounds in order, a physical inertia, arm angle count).
    ``frozen``: the read-only parameters are refused (the node is configured). ``n_arm`` and
    ``frames`` None: the chaser is not loaded, its joints and frames are not checked.
    Start-up values are checked as ``validate_changes(defaults(), values, frozen=False)``.
    """
    conflict = alias_conflict(changes)
    if conflict:
        return conflict
    changes = with_aliases(changes, current)
    merged = {**current, **changes}
    for name, value in changes.items():
        spec = _BY_NAME.get(name)
        if spec is None:
            continue
        if spec.read_only and frozen and value != current.get(name):
            return f"{name} can be changed only while the node is unconfigured (lifecycle cleanup first)"
        if not _has_kind(spec, value):
            return f"{name} must be a {spec.kind}, got {type(value).__name__} {value!r}"
        if name in _FIELD_OF_PARAM and not (name in ZERO_IS_UNSET and value == 0):
            # the scenario's and the CLI's words and bounds (an array's: each element's)
            elements = {name: value} if spec.kind != "double[]" else {f"{name}[{i}]": v for i, v in enumerate(value)}
            for where, v in elements.items():
                reason = check_field(_FIELD_OF_PARAM[name], v)
                if reason is not None:
                    return f"{where} {reason}"
        if spec.kind == "double":
            if not math.isfinite(value):
                return f"{name} must be finite, got {value}"
            if spec.lo is not None and not spec.lo <= value <= spec.hi:
                return f"{name} must be in [{spec.lo}, {spec.hi}], got {value}"
        if spec.kind == "int" and spec.lo is not None and spec.hi is not None and not spec.lo <= value <= spec.hi:
            return f"{name} must be in [{int(spec.lo)}, {int(spec.hi)}], got {value}"
        if spec.choices and value not in spec.choices:
            return f"{name} must be one of {list(spec.choices)}, got {value!r}"
        if spec.kind == "double[]":
            arr = np.asarray(value, dtype=float)
            if spec.length and arr.size != spec.length:
                return f"{name} must have {spec.length} numbers, got {arr.size}"
            if not np.all(np.isfinite(arr)):
                return f"{name} must be finite"
        if spec.kind == "string" and not spec.choices and not value and name not in ("output_dir", "scenario_file"):
            return f"{name} must not be empty"
    if merged["tf_min_s"] >= merged["tf_max_s"]:
        return f"tf_min_s ({merged['tf_min_s']}) must be < tf_max_s ({merged['tf_max_s']})"
    if frames is not None and merged["grasp_frame"] not in frames:
        return f"grasp_frame '{merged['grasp_frame']}' is not a frame of the chaser URDF"
    if n_arm is not None and len(merged["arm_initial_positions_deg"]) != n_arm:
        return f"arm_initial_positions_deg must have {n_arm} angles, got {len(merged['arm_initial_positions_deg'])}"
    problem = inertia_problem(np.asarray(merged["target.inertia"], dtype=float).reshape(3, 3))
    if problem:
        return f"target.inertia {problem}"
    size = merged["target.size"]
    if len(size) != (3 if merged["target.shape"] == "box" else 2) or min(size) <= 0:
        return f"target.size must be {'3 edges' if merged['target.shape'] == 'box' else '[radius, length]'} > 0, got {size}"
    axis_norm = math.hypot(*(float(a) for a in merged["target.approach_axis_body"]))  # hypot: no overflow
    if not 1e-9 <= axis_norm < math.inf:
        return f"target.approach_axis_body must be a finite non-zero vector, got {list(merged['target.approach_axis_body'])}"
    if merged["target.grasp_match"] == "full":
        x = np.asarray(merged["target.grasp_x_axis_body"], dtype=float)
        a = np.asarray(merged["target.approach_axis_body"], dtype=float) / axis_norm
        norm = math.hypot(*(float(c) for c in x)) if np.all(np.isfinite(x)) else math.inf  # hypot: no overflow
        if not 1e-9 <= norm < math.inf:
            return f"target.grasp_x_axis_body must be a finite non-zero vector, got {list(merged['target.grasp_x_axis_body'])}"
        off = math.degrees(math.asin(min(1.0, abs(float(x @ a)) / norm)))
        if off > 0.5:
            return f"target.grasp_x_axis_body must be perpendicular to target.approach_axis_body (it is {off:.2f} deg off)"
    return None


def _has_kind(spec: ParamSpec, value: Any) -> bool:
    """``value`` is of the spec's kind (a parameter file can hold anything)."""
    if spec.kind == "bool":
        return isinstance(value, bool)
    if spec.kind == "int":
        return isinstance(value, int) and not isinstance(value, bool)
    if spec.kind == "double":
        return isinstance(value, float | int) and not isinstance(value, bool)
    if spec.kind == "string":
        return isinstance(value, str)
    # a list from a params file, an array.array('d') from the set_parameters service
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__iter__"):
        return False
    return all(isinstance(v, float | int) and not isinstance(v, bool) for v in value)


@dataclass(frozen=True)
class NodeConfig:
    """An immutable snapshot of the parameters, taken by the worker at the start of a plan."""

    values: dict[str, Any]

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    @property
    def urdf(self) -> Path:
        return resolve_repo_path(self.values["robot_description_path"])

    def structure(self) -> tuple[Any, ...]:
        return tuple(self.values[n] for n in STRUCTURAL)
