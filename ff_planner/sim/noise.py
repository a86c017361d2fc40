"""Estimate errors of the closed-loop simulation: a GNC estimator converging on the target.

Each estimate of the target (taken at ``estimate_rate_hz``) is the true state with an error
made of two parts:

  * a bias that starts at the ``initial_*`` magnitudes and decays as exp(-t / decay_time_s),
    in a direction drawn once per run (seeded);
  * white noise drawn for every estimate, with the ``noise_*`` standard deviations.

The errors, in the world frame unless stated:

  * position: the centre of mass, m (a 3D offset; in the plane of a planar chaser);
  * attitude: a rotation of the estimated body frame, about a random axis (about world z
    for a planar chaser), deg;
  * spin rate: a relative error of the angular velocity's magnitude (``initial_spin_rate``
    is signed: +0.03 is 3 % too fast), plus white noise on each component, deg/s;
  * grasp point: an offset of the grasp point in the target's body frame, m (in the body's
    plane for a planar chaser);
  * target inertia: a relative error of the estimated inertia (all of it, scaled);
  * chaser base inertia: the plant's base has ``(1 + base_inertia_error)`` times the
    rotational inertia of the URDF, which is the planner's model (mass and centre of mass
    unchanged).

The ``default`` model is issue #10's: +3 % spin rate, 2 deg, 2 cm, 1 cm grasp point, decaying
with 3 s; 10 Hz estimates with 5 mm, 0.2 deg and 0.05 deg/s white noise; the chaser base's
inertia 5 % off. Other models come from YAML files with the same field names (any field left
out keeps the default's value); ``none`` is the model without any error.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from ff_planner.errors import ScenarioError
from ff_planner.request import TargetEstimate
from ff_planner.scenario import FieldReader
from ff_planner.target import TargetBody, TargetMotion, matrix_to_quat, quat_to_matrix

__all__ = ["NoiseModel", "NOISE_MODELS", "load_noise", "EstimateErrors", "Estimator"]


@dataclass(frozen=True)
class NoiseModel:
    """The estimate and model errors of one simulation (see the module text for units)."""

    name: str = "default"
    estimate_rate_hz: float = 10.0
    decay_time_s: float = 3.0
    initial_spin_rate: float = 0.03
    initial_attitude_deg: float = 2.0
    initial_position_m: float = 0.02
    initial_grasp_point_m: float = 0.01
    initial_target_inertia: float = 0.0
    noise_position_m: float = 0.005
    noise_attitude_deg: float = 0.2
    noise_spin_rate_deg_s: float = 0.05
    base_inertia_error: float = 0.05

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_mapping(cls, data: Any, source: str) -> NoiseModel:
        """A model from a YAML mapping; unknown fields and bad values are refused naming the
        file and field."""
        r = FieldReader(source, data)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(r.data) - known)
        if unknown:
            raise ScenarioError(source, unknown[0], f"unknown field (known: {sorted(known)})")
        base = cls()
        values: dict[str, Any] = {"name": r.string("name", Path(source).stem)}
        for f in dataclasses.fields(cls):
            if f.name == "name":
                continue
            signed = f.name in ("initial_spin_rate", "initial_target_inertia", "base_inertia_error")
            value = r.number(f.name, getattr(base, f.name), minimum=None if signed else 0.0)
            values[f.name] = value
        if values["estimate_rate_hz"] <= 0 or values["estimate_rate_hz"] > 1000:
            raise ScenarioError(source, "estimate_rate_hz", f"must be in (0, 1000] Hz, got {values['estimate_rate_hz']}")
        if values["decay_time_s"] <= 0:
            raise ScenarioError(source, "decay_time_s", f"must be > 0 s, got {values['decay_time_s']}")
        for key in ("initial_spin_rate", "initial_target_inertia", "base_inertia_error"):
            if not -0.5 <= values[key] <= 0.5:
                raise ScenarioError(source, key, f"must be a relative error in [-0.5, 0.5], got {values[key]}")
        return cls(**values)


NOISE_MODELS: dict[str, NoiseModel] = {
    "default": NoiseModel(),
    "none": NoiseModel(
        name="none",
        initial_spin_rate=0.0,
        initial_attitude_deg=0.0,
        initial_position_m=0.0,
        initial_grasp_point_m=0.0,
        noise_position_m=0.0,
        noise_attitude_deg=0.0,
        noise_spin_rate_deg_s=0.0,
        base_inertia_error=0.0,
    ),
}
"""The built-in models, by name."""


def load_noise(name_or_path: str) -> NoiseModel:
    """A built-in model (``NOISE_MODELS``) or one from a YAML file."""
    if name_or_path in NOISE_MODELS:
        return NOISE_MODELS[name_or_path]
    path = Path(name_or_path)
    if not path.is_file():
        raise ScenarioError(name_or_path, "<file>", f"is neither a built-in noise model {sorted(NOISE_MODELS)} nor a file")
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(str(path), "<file>", f"cannot be read as YAML: {exc}") from exc
    return NoiseModel.from_mapping(data, str(path))


@dataclass(frozen=True)
class EstimateErrors:
    """The errors of one estimate (for the result's time series)."""

    t: float
    position_m: float
    attitude_deg: float
    spin_rate_deg_s: float
    grasp_point_m: float


class Estimator:
    """Estimates of a true target motion with a ``NoiseModel``'s errors.

    Args:
        truth: the target's true motion (plan time = simulation time).
        model: the errors.
        rng: the run's random generator (directions of the biases, the white noise).
        planar: keep every error in the plane (world x-y, rotations about z) of a planar chaser.
    """

    def __init__(self, truth: TargetMotion, model: NoiseModel, rng: np.random.Generator, planar: bool) -> None:
        self.truth = truth
        self.model = model
        self.rng = rng
        self.planar = planar
        self._dir_position = self._unit()
        self._dir_attitude = np.array([0.0, 0.0, 1.0]) * (1 if rng.random() < 0.5 else -1) if planar else self._unit()
        self._dir_grasp = self._unit()

    def _unit(self) -> np.ndarray:
        v = self.rng.normal(size=3)
        if self.planar:
            v[2] = 0.0
        return v / np.linalg.norm(v)

    def _white(self, sigma: float) -> np.ndarray:
        """A white-noise vector (position): in the world's x-y plane for a planar chaser."""
        v = self.rng.normal(size=3) * sigma
        if self.planar:
            v[2] = 0.0
        return v

    def _white_rotation(self, sigma: float) -> np.ndarray:
        """A white-noise rotation vector or rate: about world z only for a planar chaser."""
        v = self.rng.normal(size=3) * sigma
        if self.planar:
            v[:2] = 0.0
        return v

    def body(self, t: float) -> TargetBody:
        """The estimated body at time t: grasp point and inertia with their (decaying) bias."""
        m, decay = self.model, math.exp(-t / self.model.decay_time_s)
        b = self.truth.body
        # the offset is drawn in the body frame; for a planar chaser in its x-y plane, which a
        # flat spin keeps in the world's plane
        grasp = b.grasp_point_body + decay * m.initial_grasp_point_m * self._dir_grasp
        return dataclasses.replace(b, grasp_point_body=grasp, inertia=b.inertia * (1.0 + decay * m.initial_target_inertia))

    def estimate(self, t: float) -> tuple[TargetEstimate, EstimateErrors]:
        """The estimate taken at time t (stamped t) and its errors."""
        m, decay = self.model, math.exp(-t / self.model.decay_time_s)
        st = self.truth.state_at(t)
        dp = decay * m.initial_position_m * self._dir_position + self._white(m.noise_position_m)
        dth = decay * math.radians(m.initial_attitude_deg) * self._dir_attitude + self._white_rotation(math.radians(m.noise_attitude_deg))
        R_est = pin.exp3(dth) @ quat_to_matrix(st.orientation)
        w = np.asarray(st.angular_velocity, dtype=float)
        w_est = w * (1.0 + decay * m.initial_spin_rate) + self._white_rotation(math.radians(m.noise_spin_rate_deg_s))
        est = TargetEstimate(
            stamp_s=t,
            com_position=np.asarray(st.com_position, dtype=float) + dp,
            com_velocity=np.asarray(st.com_velocity, dtype=float),
            orientation=matrix_to_quat(R_est),
            angular_velocity=w_est,
        )
        errors = EstimateErrors(
            t=t,
            position_m=float(np.linalg.norm(dp)),
            attitude_deg=math.degrees(float(np.linalg.norm(dth))),
            spin_rate_deg_s=math.degrees(float(np.linalg.norm(w_est - w))),
            grasp_point_m=decay * m.initial_grasp_point_m,
        )
        return est, errors
