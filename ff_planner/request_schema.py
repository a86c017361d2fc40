"""One table of the planning request's numeric fields: name, unit, bounds, doc, and the names
the scenario file, the node's parameters and the CLI give them. The scenario reader, the
node's parameter descriptors, the CLI and ``CaptureRequest.checked`` all take their bounds
from here, so the same out-of-range value is refused with the same bounds everywhere
(issue #24).

A bound is inclusive unless the field says otherwise (``lo_open``): ``tf_min_s`` in
[0.01, 3600] s, ``sample_period_s`` in [0.001, 0.1] s. ``check`` returns the refusal's
reason (None: in bounds), in the words every door uses: "must be in [lo, hi] unit, got v".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["RequestField", "REQUEST_FIELDS", "field", "check", "bounds_text"]


@dataclass(frozen=True)
class RequestField:
    name: str
    """The request's (and the scenario's ``problem`` / ``target`` key's) name."""
    unit: str
    lo: float
    hi: float
    doc: str
    node_param: str | None = None
    """The node parameter that sets it (None: none)."""
    cli_flag: str | None = None
    """The ``ff-planner plan`` option that overrides it (None: none)."""
    lo_open: bool = False
    """The lower bound is excluded (a value must be > lo)."""
    integer: bool = False


REQUEST_FIELDS: tuple[RequestField, ...] = (
    RequestField("tf_min_s", "s", 0.01, 3600.0, "lower bound of the manoeuvre time t_f", node_param="tf_min_s"),
    RequestField("tf_max_s", "s", 0.01, 3600.0, "upper bound of the manoeuvre time t_f", node_param="tf_max_s"),
    RequestField(
        "tf_guess_s", "s", 0.01, 3600.0, "first t_f guess of the cold pipeline (within the t_f bounds)", node_param="tf_guess_s"
    ),
    RequestField("kappa", "", 0.0, 1e6, "Eq. 9 weights (|w_b(t_f)|, int dphi^T dphi, int tau^T tau), each", node_param="kappa"),
    RequestField(
        "kinetic_energy_max_j",
        "J",
        0.0,
        1e9,
        "bound on the chaser's kinetic energy at t_f (none: null in a scenario, 0 on the node)",
        node_param="kinetic_energy_max_j",
        lo_open=True,
    ),
    RequestField("collision_margin_m", "m", 0.0, 1.0, "clearance kept between bodies in the NLP", node_param="collision_margin_m"),
    RequestField(
        "sample_period_s",
        "s",
        0.001,
        0.1,
        "largest spacing of a plan's samples (plan file, momentum diagnostics)",
        node_param="sample_period_s",
        cli_flag="--sample-period",
    ),
    RequestField("nodes", "", 4, 200, "step-2 nodes", node_param="nodes", cli_flag="--nodes", integer=True),
    RequestField("step1_nodes", "", 4, 200, "step-1 trapezoidal nodes", node_param="step1_nodes", integer=True),
    RequestField("mass", "kg", 1e-3, 1e7, "target mass", node_param="target.mass"),
    RequestField(
        "feature_radius_m",
        "m",
        0.0,
        10.0,
        "grasp feature (nozzle) radius: a cylinder from the grasp point inward (0: none)",
        node_param="target.feature_radius_m",
    ),
)

_BY_NAME = {f.name: f for f in REQUEST_FIELDS}


def field(name: str) -> RequestField:
    """The field called ``name`` (KeyError if there is none)."""
    return _BY_NAME[name]


def bounds_text(f: RequestField) -> str:
    """ "[lo, hi] unit" (or "(lo, hi]")."""
    unit = f" {f.unit}" if f.unit else ""
    return f"{'(' if f.lo_open else '['}{f.lo:g}, {f.hi:g}]{unit}"


def check(name: str, value: float) -> str | None:
    """None if ``value`` is a finite number within the field's bounds, else the reason."""
    f = _BY_NAME[name]
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"must be a number in {bounds_text(f)}, got {value!r}"
    if f.integer and not float(value).is_integer():
        return f"must be an integer in {bounds_text(f)}, got {value!r}"
    v = float(value)
    below = v <= f.lo if f.lo_open else v < f.lo
    if not math.isfinite(v) or below or v > f.hi:
        return f"must be in {bounds_text(f)}, got {value:g}"
    return None
