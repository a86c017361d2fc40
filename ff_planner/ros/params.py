"""The node's parameter descriptors for rclpy (types, ranges, choices) from the ROS-free
parameter table ``ff_planner.online.params`` (re-exported here: ``ff_planner.ros.params`` is
where the node, its tools and users have imported SPECS, NodeConfig and validate_changes from)."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ff_planner.online.params import *  # noqa: F403 - the table, re-exported
from ff_planner.online.params import ParamSpec
from ff_planner.online.params import __all__ as _table_all

__all__ = [*_table_all, "descriptor"]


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
