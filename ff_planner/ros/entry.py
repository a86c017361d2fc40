"""The ``ff-planner-node`` command's entry point: ``--help`` answers from the parameter table
alone (no chaser, no NLP, no ROS context: well under 2 s), anything else starts the node
(``ff_planner.ros.node.main``).

Only the arguments before ``--ros-args`` are the command's own: ``-h`` / ``--help`` there
prints the usage and exits 0; an argument the command does not know is refused (exit 2) with
the usage, instead of being passed to rclpy unread.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

__all__ = ["node_main", "node_usage"]

_EXAMPLES = """\
examples:
  ff-planner-node                                            # the defaults (config/ff_planner.yaml)
  ff-planner-node --ros-args --params-file config/ff_planner.yaml -r target/odometry:=/gnc/target
  ff-planner-node --ros-args -p capture_window_s:=60.0 -p output_dir:=out
  ros2 param set /ff_planner latency_allowance_s 4.0         # at run time, validated as at start-up
"""

_TOPICS = """\
topics (relative names are in the node's namespace; ~ is the node's own):
  in   target/odometry       nav_msgs/Odometry             target estimate (pose of its com frame, twist in body frame)
  in   joint_states          sensor_msgs/JointState        the measured arm (chaser_state_source: measured)
  in   chaser/odometry       nav_msgs/Odometry             the measured base
  in   ~/plan_request        ff_planner_msgs/PlanRequest   an explicit request, answered on ~/plan_result
  act  ~/plan_capture        ff_planner_msgs/action/PlanCapture
  out  ~/joint_trajectory    trajectory_msgs/JointTrajectory (stamped at the capture's start)
  out  ~/base_trajectory     trajectory_msgs/MultiDOFJointTrajectory
  out  ~/momentum            ff_planner_msgs/MomentumDiagnostics
  out  ~/plan_result         ff_planner_msgs/PlanResult    every answer, with its status and reason
  out  ~/markers, /diagnostics (heartbeat: wait for 'state: idle' before streaming)
"""

_EXIT = """\
exit codes: 0 stopped (SIGINT / SIGTERM / lifecycle shutdown); 1 the planner's worker did not
stop (stuck in native code); 2 a bad command-line argument. A bad parameter value does not
exit: configure fails with the reason (lifecycle state 'unconfigured'), see /diagnostics.
"""


def node_usage() -> str:
    """The usage text: synopsis, topics, every parameter (type, default, range, meaning),
    exit codes and examples."""
    from ff_planner.online.params import SPECS, defaults

    values = defaults()
    rows = []
    for spec in SPECS:
        bounds = ""
        if spec.choices:
            bounds = "|".join(spec.choices)
        elif spec.lo is not None or spec.hi is not None:
            bounds = f"[{spec.lo:g}, {spec.hi:g}]" if spec.lo is not None and spec.hi is not None else ""
        default = values.get(spec.name, "")
        flag = " (only while unconfigured)" if spec.read_only else ""
        rows.append(f"  {spec.name} ({spec.kind}, default {default!r}{', ' + bounds if bounds else ''}){flag}\n      {spec.description}")
    return (
        "usage: ff-planner-node [-h] [--ros-args ...]\n\n"
        "The ff_planner ROS 2 planning service (node 'ff_planner', a lifecycle node; with autostart it\n"
        "configures and activates itself). Plans the next verified capture window for each target\n"
        "estimate and publishes the arm's JointTrajectory.\n\n"
        + _TOPICS
        + "\nparameters (-p name:=value after --ros-args, or a --params-file):\n"
        + "\n".join(rows)
        + "\n\n"
        + _EXIT
        + "\n"
        + _EXAMPLES
    )


def node_main(argv: Sequence[str] | None = None) -> int:
    """``ff-planner-node``: ``--help`` prints ``node_usage``; otherwise the node runs."""
    args = list(sys.argv if argv is None else argv)
    own = args[1 : args.index("--ros-args")] if "--ros-args" in args else args[1:]
    if any(a in ("-h", "--help") for a in own):
        print(node_usage())
        return 0
    unknown = [a for a in own if a.startswith("-")]
    if unknown:
        print(f"ff-planner-node: unknown argument {unknown[0]!r} (ROS arguments go after --ros-args)\n", file=sys.stderr)
        print(node_usage(), file=sys.stderr)
        return 2
    from ff_planner.ros.node import main

    return main(args)
