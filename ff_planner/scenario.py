"""Capture scenarios as YAML files, validated with errors that name the file and the field.

A scenario holds the chaser (URDF, root joint, grasp frame, initial base pose and arm
angles), the target (mass properties, shape, grasp feature and its state at a stated
instant) and the problem settings (time bounds, node counts, Eq. 9 weights, optional
kinetic-energy bound, collision margin). See ``config/scenarios/paper_sc_target.yaml``.
An optional ``capture`` section sets what happens at and after contact in a simulation
through capture (``ff_planner.sim.capture.CaptureSettings``, issue #25: the envelope, the
closing and lock times, the reaction wheels): its keys and types are checked here, their
ranges where the simulation takes them (``CAPTURE_KEYS``).

``target.state_time`` says which instant the target's pose refers to:
  * ``t0``: the pose at the manoeuvre's start (a live GNC estimate);
  * ``t_f``: the pose at contact (the paper's r_gf: the start is timed so that the grasp
    feature is there at capture).

Every key is checked: an unknown one (a misspelling, a section of another tool) is refused
naming its dotted path and, where one is close, the field it was probably meant to be
(``problem.colision_margin_m: unknown field; did you mean 'collision_margin_m'?``), and a
missing field names a close unknown key beside it. A relative ``chaser.urdf`` is taken from
the scenario file's folder; if no such file is there, from the bundled files' root
(``ff_planner.paths.data_root``: the bundled scenarios name ``config/urdf/...``).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
import yaml

from ff_planner.errors import ScenarioError
from ff_planner.model.robot import Chaser, RootJoint
from ff_planner.paths import resolve_repo_path
from ff_planner.prechecks import plane_problems
from ff_planner.request import CaptureRequest, MayerUnit
from ff_planner.request_schema import check as check_field
from ff_planner.target import DEFAULT_FEATURE_RADIUS_M, GRASP_MATCHES, GraspMatch, TargetBody, TargetShape, TargetState, inertia_problem

__all__ = [
    "ScenarioError",
    "ChaserSpec",
    "TargetSpec",
    "ProblemSpec",
    "Scenario",
    "FieldReader",
    "load_scenario",
    "parse_scenario",
    "request_from_scenario",
    "CAPTURE_KEYS",
]

CAPTURE_KEYS: dict[str, type] = {
    "position_tolerance_m": float,
    "velocity_tolerance_mps": float,
    "closing_time_s": float,
    "lock_time_s": float,
    "attitude_control": bool,
    "wheel_torque_nm": float,
    "wheel_momentum_nms": float,
    "rest_rate_deg_s": float,
    "acs_max_s": float,
}
"""The ``capture`` section's keys and types: ``CaptureSettings``'s fields (a test keeps them
the same)."""

QUATERNION_TOLERANCE = 1e-6

StateTime = Literal["t0", "t_f"]
MomentumCondition = Literal["eq6", "none"]


@dataclass(frozen=True)
class ChaserSpec:
    urdf: Path
    root_joint: RootJoint
    grasp_frame: str
    base_position: np.ndarray
    base_orientation: np.ndarray
    q_arm0: np.ndarray
    """Initial arm joint angles, rad."""


@dataclass(frozen=True)
class TargetSpec:
    body: TargetBody
    state: TargetState
    state_time: StateTime
    """``"t0"`` or ``"t_f"``: the instant ``state`` refers to (``state.t`` is 0 for both;
    for ``t_f`` the planner re-times it to the solution's t_f)."""


@dataclass(frozen=True)
class ProblemSpec:
    tf_min_s: float
    tf_max_s: float
    nodes: int
    step1_nodes: int
    kappa: tuple[float, float, float]
    kinetic_energy_max_j: float | None
    collision_margin_m: float
    momentum_condition: MomentumCondition
    """``"eq6"`` (enforce Eq. 6 at t_f) or ``"none"``."""
    mayer_omega_unit: MayerUnit
    """Unit of |w_b(t_f)| in the Mayer term of Eq. 9: ``"deg/s"`` or ``"rad/s"``."""
    tf_guess_s: float | None = None
    """First t_f guess of the cold pipeline, s (optional; see ``CaptureRequest.tf_guess_s``)."""
    sample_period_s: float = 0.01
    """The plan file's samples are at most this far apart, s."""


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    source: str
    chaser: ChaserSpec
    target: TargetSpec
    problem: ProblemSpec
    capture: dict[str, float | bool] = field(default_factory=dict)
    """The ``capture`` section as written (``CAPTURE_KEYS``; empty: the simulation's defaults)."""


class _Reader:
    """Typed access to a YAML mapping; every failure names ``source`` and the dotted field.

    The reader remembers every key it was asked for (present or not): ``refuse_unknown``
    then refuses the keys nobody asked for, with a did-you-mean from the asked ones."""

    def __init__(self, source: str, data: Any, prefix: str = "") -> None:
        self.source = source
        self.prefix = prefix
        if not isinstance(data, dict):
            raise ScenarioError(source, prefix or "<top level>", f"must be a mapping, got {type(data).__name__}")
        self.data = data
        self.asked: set[str] = set()

    def refuse_unknown(self) -> None:
        """Raise ScenarioError for the first key (in file order) that no read asked for."""
        for key in self.data:
            if key in self.asked:
                continue
            name = str(key)
            close = difflib.get_close_matches(name, sorted(self.asked), n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else f" (known here: {', '.join(sorted(self.asked))})"
            raise self.fail(name, f"unknown field{hint}")

    def _missing(self, key: str) -> ScenarioError:
        # strays: keys that are no field of this section (a valid key read later is none)
        strays = [str(k) for k in self.data if k not in self.asked and str(k) != key and str(k) not in SECTION_KEYS.get(self.prefix, ())]
        close = difflib.get_close_matches(key, strays, n=1, cutoff=0.6)
        return self.fail(key, "missing" + (f" (is {close[0]!r} a misspelling of it?)" if close else ""))

    def _field(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def fail(self, key: str, reason: str) -> ScenarioError:
        return ScenarioError(self.source, self._field(key), reason)

    def section(self, key: str) -> _Reader:
        self.asked.add(key)
        if key not in self.data:
            raise self._missing(key)
        return _Reader(self.source, self.data[key], self._field(key))

    def raw(self, key: str, default: Any = ...) -> Any:
        self.asked.add(key)
        if key not in self.data:
            if default is ...:
                raise self._missing(key)
            return default
        return self.data[key]

    def string(self, key: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"must be a non-empty string, got {value!r}")
        if choices and value not in choices:
            raise self.fail(key, f"must be one of {list(choices)}, got {value!r}")
        return value

    def number(self, key: str, default: Any = ..., *, minimum: float | None = None, positive: bool = False) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value}")
        if positive and value <= 0:
            raise self.fail(key, f"must be > 0, got {value}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value}")
        return value

    def bounded(self, key: str, default: Any = ..., *, name: str | None = None) -> float:
        """A number within the request field's bounds (``ff_planner.request_schema``: the same
        bounds the CLI, the node's parameters and ``CaptureRequest.checked`` use)."""
        value = self.number(key, default)
        reason = check_field(name or key, value)
        if reason is not None:
            raise self.fail(key, reason)
        return value

    def bounded_integer(self, key: str, default: Any = ...) -> int:
        """An integer within the request field's bounds (as ``bounded``)."""
        value = self.integer(key, default, minimum=-(2**62))
        reason = check_field(key, value)
        if reason is not None:
            raise self.fail(key, reason)
        return value

    def integer(self, key: str, default: Any = ..., *, minimum: int) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {value!r}")
        if value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value}")
        return value

    def array(self, key: str, shape: tuple[int, ...], default: Any = ...) -> np.ndarray:
        value = self.raw(key, default)
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(key, f"must be numbers of shape {list(shape)}, got {value!r}") from None
        if arr.shape != shape:
            raise self.fail(key, f"must have shape {list(shape)}, got {list(arr.shape)}")
        if not np.all(np.isfinite(arr)):
            raise self.fail(key, "must be finite (no NaN or inf)")
        return arr

    def quaternion(self, key: str, default: Any = ...) -> np.ndarray:
        q = self.array(key, (4,), default)
        n = float(np.linalg.norm(q))
        if abs(n - 1.0) > QUATERNION_TOLERANCE:
            raise self.fail(key, f"must be a unit quaternion [x, y, z, w], norm is {n:.6g}")
        return q / n


SECTION_KEYS: dict[str, tuple[str, ...]] = {
    "": ("name", "description", "chaser", "target", "problem", "capture"),
    "capture": tuple(CAPTURE_KEYS),
    "chaser": ("urdf", "root_joint", "grasp_frame", "base_position", "base_orientation", "q_arm0_deg"),
    "target": (
        "mass",
        "inertia",
        "shape",
        "size",
        "state_time",
        "com_position",
        "orientation",
        "angular_velocity_deg_s",
        "com_velocity",
        "grasp_point_body",
        "approach_axis_body",
        "feature_radius_m",
        "grasp_match",
        "grasp_x_axis_body",
    ),
    "problem": (
        "tf_min_s",
        "tf_max_s",
        "nodes",
        "step1_nodes",
        "kappa",
        "kinetic_energy_max_j",
        "collision_margin_m",
        "momentum_condition",
        "mayer_omega_unit",
        "sample_period_s",
        "tf_guess_s",
    ),
}
"""Every key a scenario section has (a test checks them against what the reader asks for): a
missing field's hint names only a key that is none of them."""

FieldReader = _Reader
"""Typed, validated access to a YAML mapping (for other YAML inputs, e.g. noise models)."""


def _inertia(r: _Reader, key: str) -> np.ndarray:
    inertia = r.array(key, (3, 3))
    problem = inertia_problem(inertia)
    if problem:
        raise r.fail(key, problem)
    return inertia


def _target(r: _Reader) -> TargetSpec:
    shape = cast(TargetShape, r.string("shape", choices=("box", "cylinder")))
    size = r.array("size", (3,) if shape == "box" else (2,))
    if np.any(size <= 0):
        raise r.fail("size", f"must be > 0, got {size.tolist()}")
    axis = r.array("approach_axis_body", (3,))
    if np.linalg.norm(axis) < 1e-9:
        raise r.fail("approach_axis_body", "must be a non-zero vector")
    body = TargetBody(
        mass=r.bounded("mass"),
        inertia=_inertia(r, "inertia"),
        shape=shape,
        size=tuple(float(s) for s in size),
        grasp_point_body=r.array("grasp_point_body", (3,)),
        approach_axis_body=axis / np.linalg.norm(axis),
        feature_radius=r.bounded("feature_radius_m", DEFAULT_FEATURE_RADIUS_M),
        grasp_match=cast(GraspMatch, r.string("grasp_match", "axis", choices=GRASP_MATCHES)),
        grasp_x_axis_body=r.array("grasp_x_axis_body", (3,)) if r.raw("grasp_x_axis_body", None) is not None else None,
    )
    problem = body.grasp_frame_problem()
    if problem is not None:
        raise r.fail("grasp_x_axis_body", problem)
    state = TargetState(
        t=0.0,
        com_position=r.array("com_position", (3,)),
        com_velocity=r.array("com_velocity", (3,), [0.0, 0.0, 0.0]),
        orientation=r.quaternion("orientation"),
        angular_velocity=np.radians(r.array("angular_velocity_deg_s", (3,))),
    )
    state_time = cast(StateTime, r.string("state_time", "t0", choices=("t0", "t_f")))
    r.refuse_unknown()
    return TargetSpec(body=body, state=state, state_time=state_time)


def _problem(r: _Reader) -> ProblemSpec:
    tf_min = r.bounded("tf_min_s")
    tf_max = r.bounded("tf_max_s")
    if tf_max <= tf_min:
        raise r.fail("tf_max_s", f"must be > tf_min_s ({tf_min}), got {tf_max}")
    kappa = r.array("kappa", (3,))
    for k in kappa:
        reason = check_field("kappa", float(k))
        if reason is not None:
            raise r.fail("kappa", f"each weight {reason} (weights {kappa.tolist()})")
    t_max = r.raw("kinetic_energy_max_j", None)
    guess = None if r.raw("tf_guess_s", None) is None else r.bounded("tf_guess_s")
    if guess is not None and not tf_min <= guess <= tf_max:
        raise r.fail("tf_guess_s", f"must be within [tf_min_s, tf_max_s] = [{tf_min}, {tf_max}], got {guess}")
    spec = ProblemSpec(
        tf_min_s=tf_min,
        tf_max_s=tf_max,
        nodes=r.bounded_integer("nodes"),
        step1_nodes=r.bounded_integer("step1_nodes", 20),
        kappa=(float(kappa[0]), float(kappa[1]), float(kappa[2])),
        kinetic_energy_max_j=None if t_max is None else r.bounded("kinetic_energy_max_j"),
        collision_margin_m=r.bounded("collision_margin_m", 0.05),
        momentum_condition=cast(MomentumCondition, r.string("momentum_condition", "eq6", choices=("eq6", "none"))),
        mayer_omega_unit=cast(MayerUnit, r.string("mayer_omega_unit", "deg/s", choices=("deg/s", "rad/s"))),
        sample_period_s=r.bounded("sample_period_s", 0.01),
        tf_guess_s=guess,
    )
    r.refuse_unknown()
    return spec


def _scenario_path(r: _Reader, key: str, folder: Path | None) -> Path:
    """The file ``key`` names: absolute as written; relative, from ``folder`` (the scenario
    file's) if it is there, else from the bundled files' root."""
    written = Path(r.string(key))
    candidates = [written] if written.is_absolute() else ([folder / written] if folder is not None else []) + [resolve_repo_path(written)]
    for path in candidates:
        if path.is_file():
            return path
    tried = " or ".join(str(c) for c in candidates)
    raise r.fail(key, f"file {tried} does not exist")


def _chaser(r: _Reader, folder: Path | None) -> ChaserSpec:
    urdf = _scenario_path(r, "urdf", folder)
    q_arm0 = r.raw("q_arm0_deg")
    if not isinstance(q_arm0, list) or not q_arm0:
        raise r.fail("q_arm0_deg", f"must be a non-empty list of angles in deg, got {q_arm0!r}")
    spec = ChaserSpec(
        urdf=urdf,
        root_joint=cast(RootJoint, r.string("root_joint", choices=("planar", "free_flyer"))),
        grasp_frame=r.string("grasp_frame"),
        base_position=r.array("base_position", (3,), [0.0, 0.0, 0.0]),
        base_orientation=r.quaternion("base_orientation", [0.0, 0.0, 0.0, 1.0]),
        q_arm0=np.radians(r.array("q_arm0_deg", (len(q_arm0),))),
    )
    r.refuse_unknown()
    return spec


def parse_scenario(data: Any, source: str, folder: Path | None = None) -> Scenario:
    """A scenario from already-parsed YAML ``data``; ``source`` names it in errors, ``folder``
    is where its relative paths are looked for first (``load_scenario``: the file's folder;
    None: the bundled files' root only). Unknown keys are refused (the module text)."""
    r = _Reader(source, data)
    scenario = Scenario(
        name=r.string("name"),
        description=r.string("description", "-"),
        source=source,
        chaser=_chaser(r.section("chaser"), folder),
        target=_target(r.section("target")),
        problem=_problem(r.section("problem")),
        capture=_capture(r.section("capture")) if r.raw("capture", None) is not None else {},
    )
    r.refuse_unknown()
    return scenario


def _capture(r: _Reader) -> dict[str, float | bool]:
    """The optional ``capture`` section: the keys given, typed (``CAPTURE_KEYS``)."""
    out: dict[str, float | bool] = {}
    for key, kind in CAPTURE_KEYS.items():
        if key not in r.data:
            r.asked.add(key)
            continue
        if kind is bool:
            value = r.raw(key)
            if not isinstance(value, bool):
                raise r.fail(key, f"must be true or false, got {value!r}")
            out[key] = value
        else:
            out[key] = r.number(key, positive=True)
    r.refuse_unknown()
    return out


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file.

    Raises:
        ScenarioError: the file cannot be read or parsed, or a field is invalid; the message
            is ``"<file>: <field>: <reason>"``.
    """
    p = Path(path)
    source = str(p)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ScenarioError(source, "", f"cannot read: {exc.strerror}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ScenarioError(source, "", f"invalid YAML{where}: {getattr(exc, 'problem', exc)}") from exc
    return parse_scenario(data, source, p.resolve().parent)


def request_from_scenario(scenario: Scenario, chaser: Chaser) -> CaptureRequest:
    """The planning request a scenario describes, for ``chaser`` (loaded from its ``chaser``
    section); raises ScenarioError if the arm angles do not fit the chaser."""
    c, t, p = scenario.chaser, scenario.target, scenario.problem
    if len(c.q_arm0) != chaser.n_arm:
        raise ScenarioError(scenario.source, "chaser.q_arm0_deg", f"has {len(c.q_arm0)} angles, the arm has {chaser.n_arm} joints")
    request = CaptureRequest(
        target_body=t.body,
        target_state=t.state,
        state_at_tf=t.state_time == "t_f",
        q0=chaser.configuration(c.q_arm0, c.base_position, c.base_orientation),
        tf_min_s=p.tf_min_s,
        tf_max_s=p.tf_max_s,
        kappa=p.kappa,
        kinetic_energy_max_j=p.kinetic_energy_max_j,
        collision_margin_m=p.collision_margin_m,
        eq6=p.momentum_condition == "eq6",
        mayer_omega_unit=p.mayer_omega_unit,
        sample_period_s=p.sample_period_s,
        tf_guess_s=p.tf_guess_s,
    )
    for problem in plane_problems(chaser, request):  # a planar chaser: the target must be in its plane
        field = _SCENARIO_FIELDS.get(problem.field, problem.field)
        raise ScenarioError(scenario.source, field, f"{problem.reason} (chaser.root_joint is planar: the capture is in the x-y plane)")
    return request


_SCENARIO_FIELDS = {"target.angular_velocity": "target.angular_velocity_deg_s"}
"""Request fields named as the scenario file names them, where the names differ."""
