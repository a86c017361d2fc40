"""The node's parameter descriptors for rclpy (types, ranges, choices) from the ROS-free
parameter table ``ff_planner.online.params`` (re-exported here: ``ff_planner.ros.params`` is
where the node, its tools and users have imported SPECS, NodeConfig and validate_changes from)."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

from ff_planner.online.param_aliases import DEPRECATED_BY_OLD, alias_conflict, deprecation_notice, with_aliases
from ff_planner.online.params import *  # noqa: F403 - the table, re-exported
from ff_planner.online.params import ParamSpec
from ff_planner.online.params import __all__ as _table_all

__all__ = [*_table_all, "descriptor", "with_alias_parameters", "alias_overrides"]


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    # read-only specs are enforced by the node (changeable while unconfigured), not by rclpy
    suffix = " (changeable only while the node is unconfigured)" if spec.read_only else ""
    d = ParameterDescriptor(description=spec.description + suffix)
    d.type = {
        "double": ParameterType.PARAMETER_DOUBLE,
        "int": ParameterType.PARAMETER_INTEGER,
        "bool": ParameterType.PARAMETER_BOOL,
        "string": ParameterType.PARAMETER_STRING,
        "double[]": ParameterType.PARAMETER_DOUBLE_ARRAY,
    }[spec.kind]
    if spec.kind == "double" and spec.lo is not None:
        d.floating_point_range = [FloatingPointRange(from_value=spec.lo, to_value=spec.hi, step=0.0)]
    if spec.kind == "int" and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    if spec.choices:
        d.additional_constraints = "one of: " + ", ".join(spec.choices)
    if spec.length:
        d.additional_constraints = f"exactly {spec.length} numbers"
    return d


def _parameter(name: str, value: Any) -> Parameter:
    """A Parameter of ``value`` (an array as a list: rclpy types lists, not every sequence)."""
    if not isinstance(value, str | bytes) and hasattr(value, "__iter__"):
        value = list(value)
    return Parameter(name, value=value)


def with_alias_parameters(params: list[Parameter], current: dict[str, Any]) -> tuple[list[Parameter], list[str]]:
    """A batch of parameters with the deprecated names' partners added (``param_aliases``):
    the node's pre-set-parameters callback, and its start-up overrides. Returns the batch and a
    deprecation warning for each old name in it. Never raises: a value it cannot carry over
    is left for the validation to refuse under the name it was given."""
    given = {p.name: p.value for p in params}
    warnings = [deprecation_notice(n) for n in given if n in DEPRECATED_BY_OLD]
    added: list[Parameter] = []
    for name, value in with_aliases(given, current).items():
        if name in given:
            continue
        try:
            added.append(_parameter(name, value))
        except (TypeError, ValueError):
            continue
    return [*params, *added], warnings


def alias_overrides(overrides: dict[str, Parameter], initial: dict[str, Any]) -> tuple[dict[str, Parameter], list[str], str | None]:
    """The start-up overrides (a parameter file, ``-p``) with the deprecated names' partners
    added, a deprecation warning for each old name given, and why the start-up values must be
    refused if an old name and its new one disagree (``alias_conflict``; None: they agree)."""
    batch, warnings = with_alias_parameters(list(overrides.values()), initial)
    conflict = alias_conflict({p.name: p.value for p in overrides.values()})
    return {p.name: p for p in batch}, warnings, conflict


def declare(node: Any, spec: ParamSpec, default: Any) -> str | None:
    """Declare one parameter of ``node`` (an ``rclpy.node.Node``). A start-up value of the
    wrong type or out of range is not taken: the default is, and the refusal is returned (the
    node's configure fails naming it); an integer given for a double (``tf_min_s: 1`` in a
    YAML file) is taken as that double."""
    overrides = node._parameter_overrides
    override = overrides.get(spec.name)
    if override is not None and spec.kind == "double" and override.type_ == Parameter.Type.INTEGER:
        overrides[spec.name] = Parameter(spec.name, value=float(override.value))
    if override is not None and spec.kind == "double[]" and override.type_ == Parameter.Type.INTEGER_ARRAY:
        overrides[spec.name] = Parameter(spec.name, value=[float(v) for v in override.value])
    try:
        node.declare_parameter(spec.name, default, descriptor(spec))
    except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
        node.declare_parameter(spec.name, default, descriptor(spec), ignore_override=True)
        return f"{spec.name}: the start-up value {overrides[spec.name].value!r} is refused ({exc})"
    return None
