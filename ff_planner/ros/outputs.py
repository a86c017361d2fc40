"""What the node sends: trajectories, momentum, markers, results, diagnostics, plan files.

- a published plan (``Outcome.publish``): ``~/joint_trajectory`` and ``~/base_trajectory``
  stamped at its start (node clock), ``~/momentum`` and ``~/markers`` (all latched), and with
  ``execute`` a copy of the joint trajectory on ``execute_topic`` (reliable, volatile: a
  controller must not start an old plan when it connects late); a plan not published says
  why in ``~/markers``;
- one answer per outcome (``Outputs.answer``): a goal's result through its future, else a
  ``PlanResult`` (every request; estimates that were planned or superseded); and one status
  on ``/diagnostics`` (refusals at most once per kind per ``REFUSAL_REPORT_PERIOD_S``);
- with ``output_dir``, the plan's ``plan.json`` and ``plan.png``, written after the answer on
  a thread of their own (plotting took 3.6 s of the latency path when it came first).
"""

from __future__ import annotations

import concurrent.futures
from pathlib import Path
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from ff_planner.online.jobs import Answer, Job
from ff_planner.online.live import Outcome
from ff_planner.online.params import NodeConfig
from ff_planner.paths import source_tree
from ff_planner.plan import Plan
from ff_planner.plots import plot_plan
from ff_planner.ros import convert
from ff_planner.ros.qos import LATCHED_QOS, RESULT_QOS
from ff_planner.ros.status import diagnostic_level
from ff_planner.ros.throttle import RefusalThrottle
from ff_planner.status import PlanStatus
from ff_planner_msgs.msg import MomentumDiagnostics, PlanResult

if TYPE_CHECKING:
    from rclpy.node import Node

    from ff_planner.model import Chaser

__all__ = ["Outputs", "REFUSAL_REPORT_PERIOD_S", "Messages"]

REFUSAL_REPORT_PERIOD_S = 1.0
"""At most one WARN (log and /diagnostics) per kind of refusal per this period; PlanResults
still answer every request."""

Messages = tuple[JointTrajectory, MultiDOFJointTrajectory, MomentumDiagnostics]


class Outputs:
    """The node's publishers and answers (module text)."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._traj = node.create_publisher(JointTrajectory, "~/joint_trajectory", LATCHED_QOS)
        self._base = node.create_publisher(MultiDOFJointTrajectory, "~/base_trajectory", LATCHED_QOS)
        self._momentum = node.create_publisher(MomentumDiagnostics, "~/momentum", LATCHED_QOS)
        self._result = node.create_publisher(PlanResult, "~/plan_result", RESULT_QOS)
        self._markers = node.create_publisher(MarkerArray, "~/markers", LATCHED_QOS)
        self._diag = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._execute: Any = None
        """Created the first time a plan is executed (``execute``), on ``execute_topic``."""
        self._status_name = convert.status_name(node.get_fully_qualified_name())
        self.throttle = RefusalThrottle(REFUSAL_REPORT_PERIOD_S)
        self.last = {"status": "none", "message": "no plan yet"}
        """The last plan's status and text (the heartbeat's "last plan")."""
        self._files = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="ff_planner_files")

    def publish(self, outcome: Outcome, cfg: NodeConfig, request_id: str, chaser: Chaser | None, active: bool) -> Messages | None:
        """A solved plan's messages (returned), or a failed one's markers (while ``active``)."""
        plan, frame = outcome.plan, cfg["inertial_frame"]
        if not outcome.publish:
            if active:
                now = self._node.get_clock().now().to_msg()
                self._markers.publish(convert.failed_markers(plan.status, plan.status_text, now, frame))
            return None
        stamp = convert.to_time(outcome.start_s)
        messages = (
            convert.joint_trajectory(plan, stamp, frame, cfg["trajectory_point_period_s"], cfg["trajectory_include_effort"]),
            convert.base_trajectory(plan, stamp, frame),
            convert.momentum_diagnostics(plan, stamp, frame, request_id),
        )
        self._traj.publish(messages[0])
        self._base.publish(messages[1])
        self._momentum.publish(messages[2])
        self._markers.publish(convert.markers(plan, stamp, frame, chaser))
        if cfg["execute"]:
            try:
                if self._execute is None:
                    self._execute = self._node.create_publisher(JointTrajectory, cfg["execute_topic"], 10)
                    self._node.get_logger().info(f"execute: trajectories go to {self._execute.topic_name}")
                self._execute.publish(messages[0])
            except Exception as exc:  # noqa: BLE001 - published, verified: the answer stays the plan's
                self._node.get_logger().error(f"execute: the trajectory could not be sent to {cfg['execute_topic']}: {exc}")
        return messages

    def drop_execute(self) -> None:
        """Forget the controller's publisher (cleanup: ``execute_topic`` may change)."""
        if self._execute is not None:
            self._node.destroy_publisher(self._execute)
            self._execute = None

    def answer(
        self,
        job: Job,
        status: PlanStatus,
        text: str,
        frame_id: str,
        plan: Plan | None = None,
        extra: dict[str, str] | None = None,
        messages: Messages | None = None,
        record: bool = True,
    ) -> None:
        """The job's one answer and its diagnostic status (module text). ``record`` False:
        the heartbeat's last plan stays (an input refused because the node was not active
        says nothing about the planner)."""
        stamp = self._node.get_clock().now().to_msg()
        result = convert.plan_result(job.request_id, status, text, stamp, frame_id, plan=plan, estimate_age_s=job.age_s)
        if job.kind == "goal":
            job.resolve(Answer(status, text, plan, messages))
        elif job.kind == "request" or plan is not None or status is PlanStatus.SUPERSEDED:
            self._result.publish(result)
        values = {"status": str(status), "request_id": job.request_id, "input": job.kind, "estimate_age_s": f"{job.age_s:.3f}"}
        if plan is not None:
            values.update(
                solve_time_s=f"{result.solve_time_s:.3f}",
                t_f_s=f"{plan.tf:.3f}",
                l_b_final_norm=f"{plan.summary.L_b_tf_norm:.4f}",
                warm_started=str(plan.solve.warm_started),
            )
        values.update(extra or {})
        if record and status is not PlanStatus.SUPERSEDED:  # a replaced input says nothing about the planner
            self.last = {"status": str(status), "message": text}
        if status is PlanStatus.REFUSED and self.throttle.admit(text) is None:
            return  # answered (PlanResult, goal result), but not reported again this second
        self.diagnose(diagnostic_level(status), f"{status}: {text}", values)

    def refused(self, what: str, reason: str) -> None:
        """One refused input: a WARN in the log and on /diagnostics, at most one per kind per
        ``REFUSAL_REPORT_PERIOD_S`` (saying how many of the kind were held back)."""
        held = self.throttle.admit(reason)
        if held is None:
            return
        more = f" ({held} more of this kind in the last {REFUSAL_REPORT_PERIOD_S:g} s)" if held else ""
        self.diagnose(DiagnosticStatus.WARN, f"{what} refused: {reason}{more}", {"refused": reason, "suppressed": str(held)})
        self._node.get_logger().warn(f"{what} refused: {reason}{more}")

    def diagnose(self, level: bytes, message: str, values: dict[str, str]) -> None:
        msg = DiagnosticArray(status=[convert.diagnostic_status(level, message, values, self._status_name)])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._diag.publish(msg)

    def write_later(self, plan: Plan, output_dir: str, chaser: Chaser | None) -> None:
        """Queue ``plan``'s files for the file thread (``write``)."""
        self._files.submit(self.write, plan, output_dir, chaser)

    def write(self, plan: Plan, output_dir: str, chaser: Chaser | None) -> None:
        """``output_dir``/plan.json and plan.png (relative: to the source tree when running
        from one, ``make demo``'s out/, else to the working directory); a failure is logged."""
        try:
            out = Path(output_dir)
            if not out.is_absolute():
                out = (source_tree() or Path.cwd()) / out
            plan.save(out / "plan.json")
            plot_plan(plan, out / "plan.png", chaser=chaser)
            self._node.get_logger().info(f"wrote {out / 'plan.json'} and {out / 'plan.png'}")
        except Exception as exc:  # noqa: BLE001 - the plan stands; its files could not be written
            self._node.get_logger().error(f"output_dir: the plan could not be written: {exc}")

    def close(self) -> None:
        """Wait for the files still being written."""
        self._files.shutdown(wait=True)
