"""``ff-planner-node``: the ff_planner ROS 2 planning service (node name ``ff_planner``).

The node is the ROS shell around the online layer (``ff_planner.online``): it validates and
converts messages at the door (``validate``: core types), queues them in the worker's
``JobQueue`` (goals first, the newest winning; requests in order; the latest estimate), and
one worker thread plans each job through ``LivePlanner`` (which picks the start and judges
the outcome), publishes what it decided, answers, and then writes the plan's files. CasADi
releases the GIL while IPOPT runs: callbacks keep answering during a solve. Nothing symbolic
is built per request (the NLPs: at configure, and after a structural change while idle).

Every PlanRequest gets exactly one PlanResult (refusals included); an estimate replaced
before it was planned is answered ``STATUS_SUPERSEDED`` on ``~/plan_result``. Inputs that come
before the node is active (with autostart the subscriptions exist from start-up) are dropped
and counted per topic; the heartbeat says so at WARN until the node is active, and a
PlanRequest among them is answered ``STATUS_REFUSED``. The action server is ``ros.goals``.
"""

from __future__ import annotations

import collections
import os
import sys
import threading
from collections.abc import Sequence
from typing import Any

import rclpy
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError  # type: ignore[import-not-found]  # compiled, no stubs
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from ff_planner.chaser_state import ChaserState
from ff_planner.errors import FFPlannerError, RefusedInput
from ff_planner.latency import LatencyAllowance
from ff_planner.model import Chaser
from ff_planner.online.jobs import Answer, Job, JobQueue
from ff_planner.online.live import LivePlanner
from ff_planner.online.params import ALL_SPECS, NodeConfig, defaults, validate_changes
from ff_planner.outcomes import outcome_of
from ff_planner.request import TargetEstimate
from ff_planner.ros.goals import GoalServer
from ff_planner.ros.heartbeat import Beat, heartbeat, stale_inputs
from ff_planner.ros.lifecycle import WORKER_STATES, PlannerLifecycleNode
from ff_planner.ros.outputs import Outputs
from ff_planner.ros.params import alias_overrides, declare, with_alias_parameters
from ff_planner.ros.qos import ESTIMATE_QOS, LATCHED_QOS, RESULT_QOS
from ff_planner.ros.validate import check_chaser_state, check_odometry, check_request
from ff_planner.status import PlanStatus
from ff_planner_msgs.msg import PlanRequest

__all__ = ["FFPlannerNode", "main", "ESTIMATE_QOS", "RESULT_QOS", "LATCHED_QOS"]  # the QoS re-exported from ros.qos


class FFPlannerNode(PlannerLifecycleNode):
    """Node ``ff_planner``, a managed (lifecycle) node: target estimates, plan requests and
    action goals in, trajectories out. The transitions are ``ros.lifecycle``'s; with
    ``autostart`` (default true) the node configures and activates itself on its worker."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("ff_planner", **kwargs)
        initial = defaults()
        self._startup_refusals: dict[str, str] = {}
        """Start-up values rclpy itself refused (wrong type, out of range), by name: configure
        fails on them until the parameter is set to a good value."""
        aliased, notes, conflict = alias_overrides(self._parameter_overrides, initial)  # deprecated names (param_aliases)
        self._parameter_overrides.update(aliased)
        for note in notes:
            self.get_logger().warn(note)
        if conflict is not None:
            self.get_logger().warn(f"refused: {conflict}")
            self._startup_refusals["aliases"] = conflict
        for spec in ALL_SPECS:  # a refused start-up value: the default is taken, configure fails naming it
            if (refusal := declare(self, spec, initial[spec.name])) is not None:
                self._startup_refusals[spec.name] = refusal
        self._cfg_lock = threading.Lock()
        self._cfg = NodeConfig({s.name: self.get_parameter(s.name).value for s in ALL_SPECS})
        self.chaser: Chaser | None = None
        self.live: LivePlanner | None = None
        """The online policy and the planning service (from configure to cleanup)."""
        self._model_error = ""
        self.add_pre_set_parameters_callback(self._alias_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self.out = Outputs(self)
        self._received: dict[str, float] = {}
        """Input topic -> node time of the last message that passed the door (staleness)."""
        self._inputs: list[Any] = []
        """The subscriptions: while active, and while a transition towards active is under way."""
        self.queue = JobQueue()
        self._active = False
        self._autostarting = bool(self._cfg["autostart"])
        self._awaiting_active = self._autostarting  # a transition towards active is under way (guarded by queue.wake)
        self._dropped: collections.Counter[str] = collections.Counter()
        """Input topic -> messages dropped because the node was not active (reset on activate)."""
        self._kept_before_active: collections.Counter[str] = collections.Counter()
        """Chaser-state topic -> messages received while not active: kept (reset on activate)."""
        self._chaser_lock = threading.Lock()
        self._joint_states: JointState | None = None
        self._chaser_odometry: Odometry | None = None
        """The latest chaser state messages, checked together when a plan starts."""
        self.steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        # the heartbeat beats on the steady clock: under use_sim_time a ROS-time timer never
        # fires while the /clock stands still, and a simulator that holds its clock until the
        # planner says "idle" (ff-planner-sim) would wait forever for a missed beat
        self.create_timer(1.0, self._heartbeat, clock=self.steady_clock)
        self._goals = GoalServer(self)
        self._stop = threading.Event()
        self._state = "unconfigured"
        self._latency = LatencyAllowance(self._cfg["latency_allowance_s"], learn=self._cfg["learn_latency_allowance"])
        self.plans_done = 0
        if self._autostarting:
            self._subscribe()  # the inputs exist from start-up: what comes before active is counted
        self._worker = threading.Thread(target=self._run, name="ff_planner_worker", daemon=True)
        self._worker.start()

    @property
    def service(self) -> Any:
        """The planning service (``ff_planner.service.PlanningService``), None unless configured."""
        return self.live.service if self.live is not None else None

    def stopping(self) -> bool:
        return self._stop.is_set()

    # -- parameters ---------------------------------------------------------------------------
    def config(self) -> NodeConfig:
        with self._cfg_lock:
            return self._cfg

    def n_arm(self) -> int | None:
        """The chaser's arm joints (None before configure: not checked then)."""
        return self.chaser.n_arm if self.chaser else None

    def frames(self) -> set[str] | None:
        return {f.name for f in self.chaser.model.frames} if self.chaser else None

    def _alias_parameters(self, params: list[Parameter]) -> list[Parameter]:
        batch, notes = with_alias_parameters(params, self.config().values)  # an old name sets its new one, and back
        for note in notes:
            self.get_logger().warn(note)
        return batch

    def _validate_parameters(self, params: list) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        frozen = self.lifecycle_state() != "unconfigured"
        reason = validate_changes(self.config().values, changes, n_arm=self.n_arm(), frames=self.frames(), frozen=frozen)
        if reason is None and isinstance(changes.get("execute_topic"), str):
            reason = self._topic_problem("execute_topic", changes["execute_topic"])
        if reason:
            self.get_logger().warn(f"parameter change refused: {reason}")
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply_parameters(self, params: list) -> None:
        # called after a whole accepted batch is stored: swap the snapshot in one step
        with self._cfg_lock:
            self._cfg = NodeConfig({**self._cfg.values, **{p.name: p.value for p in params}})
        for p in params:
            self._startup_refusals.pop(p.name, None)
        with self.queue.wake:
            self.queue.wake.notify()

    # -- inputs -------------------------------------------------------------------------------
    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def check_odometry(self, msg: Odometry, where: str) -> TargetEstimate:
        """A target estimate at the door (``validate.check_odometry``); raises RefusedInput."""
        cfg = self.config()
        estimate = check_odometry(
            msg,
            inertial_frame=cfg["inertial_frame"],
            now_s=self.now_s(),
            max_age_s=cfg["max_estimate_age_s"],
            max_spin_rate_deg_s=cfg["max_spin_rate_deg_s"],
            where=where,
            max_distance_m=cfg["max_target_distance_m"],
            max_speed_mps=cfg["max_target_speed_mps"],
        )
        for w in estimate.warnings:
            if self.out.throttle.admit(w) is not None:
                self.get_logger().warn(w)
        return estimate

    def _dropping(self, topic: str) -> bool:
        """True (and counted) if a message on ``topic`` is dropped: the node is not active."""
        with self.queue.wake:
            if self._active:
                return False
            self._dropped[topic] += 1
        return True

    def _on_estimate(self, msg: Odometry) -> None:
        if self._dropping("target/odometry") or not self.config()["plan_on_estimate"]:
            return
        try:
            job = Job("estimate", self.check_odometry(msg, "target/odometry"))
        except RefusedInput as exc:
            self.out.refused("estimate", str(exc))
            return
        self._received["target/odometry"] = self.now_s()
        replaced = self.queue.put_estimate(job)  # latest wins over one not yet started
        if replaced is not None:
            self.answer(replaced, PlanStatus.SUPERSEDED, "a newer estimate replaced this one before it was planned")

    def _on_joint_states(self, msg: JointState) -> None:
        # kept even before the node is active: a goal queued while configuring starts from it
        self._holding_before_active("joint_states")
        with self._chaser_lock:
            self._joint_states = msg
        self._received["joint_states"] = self.now_s()

    def _on_chaser_odometry(self, msg: Odometry) -> None:
        self._holding_before_active("chaser/odometry")
        with self._chaser_lock:
            self._chaser_odometry = msg
        self._received["chaser/odometry"] = self.now_s()

    def _holding_before_active(self, topic: str) -> None:
        with self.queue.wake:
            if not self._active:
                self._kept_before_active[topic] += 1

    def measured_chaser(self, cfg: NodeConfig) -> ChaserState:
        """The measured chaser from the latest joint_states and chaser/odometry (checked
        now); raises RefusedInput with the reason."""
        with self._chaser_lock:
            joints, odom = self._joint_states, self._chaser_odometry
        return self.chaser_state(joints, odom, cfg)

    def chaser_state(self, joints: JointState | None, odom: Odometry | None, cfg: NodeConfig) -> ChaserState:
        """``joints`` and ``odom`` checked now as the chaser's state (``check_chaser_state``);
        raises RefusedInput with the reason."""
        if self.chaser is None:
            raise RefusedInput(self._model_error)
        return check_chaser_state(
            joints,
            odom,
            self.chaser,
            inertial_frame=cfg["inertial_frame"],
            now_s=self.now_s(),
            max_age_s=cfg["max_chaser_state_age_s"],
            max_spin_rate_deg_s=cfg["max_spin_rate_deg_s"],
        )

    def _on_request(self, msg: PlanRequest) -> None:
        if self._dropping("plan_request"):  # still answered: every PlanRequest gets one PlanResult
            self.answer(Job("request", None, request=msg), PlanStatus.REFUSED, self.not_active_reason(), record=False)
            return
        try:
            check_request(msg)
            job = Job("request", self.check_odometry(msg.target, "plan_request.target"), request=msg)
        except RefusedInput as exc:
            job = Job("request", None, request=msg, refusal=str(exc))
        self.queue.put_request(job)

    # -- worker -------------------------------------------------------------------------------
    def _run(self) -> None:
        if self.config()["autostart"]:
            self._autostart()
        while not self._stop.is_set():
            job: Job | None = None
            try:
                with self.queue.wake:
                    job = self._take_job()
                    stale = job is None and self._structure_stale()
                    if job is None and not stale:
                        self.queue.wake.wait(timeout=0.2)
                        continue
                    self._state = "planning" if job is not None else "building the NLPs"
                if job is None:
                    self._rebuild_now()  # a structural change: rebuilt while idle, not on the next plan's latency path
                    continue
                self._handle(job)
            except Exception as exc:  # noqa: BLE001 - a bug must not take the node (or its goals) down
                if self._stop.is_set() or not self.context.ok():
                    break  # shutting down: the publishers are gone, nobody is waiting
                self.get_logger().error(f"planning failed: {exc!r}")
                if job is not None:
                    try:
                        self.answer(job, PlanStatus.ERROR, f"internal error: {exc!r}")
                    except Exception as again:  # noqa: BLE001
                        self.get_logger().error(f"answering failed too: {again!r}")
                        job.resolve(Answer(PlanStatus.ERROR, f"internal error: {exc!r}"))
            finally:
                with self.queue.wake:
                    if self._state in WORKER_STATES:  # a transition meanwhile has set its own state
                        self._state = "idle" if self._active else self.lifecycle_state()
                    self.queue.finished_locked()

    def _structure_stale(self) -> bool:
        """A structural parameter changed since the planner was built (configured nodes only)."""
        return self.live is not None and self.live.structure_stale(self.config())

    def _building(self) -> None:
        self._state = "building the NLPs"

    def _rebuild_now(self) -> None:
        """Build what a structural change needs at once, on the worker while no plan waits (a
        24-node NLP's build took 15 s on the next plan's latency path when left to the plan)."""
        live = self.live
        if live is not None and not self._stop.is_set():
            failed = live.rebuild(self.config(), building=self._building)
            if failed:
                self.get_logger().warn(f"the planner was not rebuilt after the parameter change: {failed}")

    def _take_job(self) -> Job | None:
        """Under ``queue.wake``: the next job when active (``JobQueue.take_locked``)."""
        if not self._active:
            return None
        cfg, now = self.config(), self.now_s()
        live = self.live
        holding = live is not None and live.holding(cfg, now)
        period = live.replan_period_s(cfg, now) if live is not None else float(cfg["min_replan_period_s"])
        return self.queue.take_locked(now, period_s=period, holding=holding)

    def _handle(self, job: Job) -> None:
        cfg = job.cfg or self.config()
        if job.stop.is_set():
            self.answer(job, PlanStatus.CANCELLED, "cancelled before it was planned")
            return
        if job.kind == "goal" and job.refusal is None and not job.model_checked:
            try:
                self._goals.check_with_model(job)  # it came before configure loaded the model
            except RefusedInput as exc:
                job.refusal = str(exc)
        if job.refusal is not None or job.estimate is None:
            self.answer(job, PlanStatus.REFUSED, job.refusal or "no estimate")
            return
        live = self.live
        if live is None or self._stop.is_set():
            self.answer(job, PlanStatus.ERROR, self._model_error or "the node is shutting down")
            return
        try:
            live.ensure_service(cfg, building=self._building)  # before the chaser's state is checked: a build takes seconds
        except FFPlannerError as exc:
            self.answer(job, outcome_of(exc).status, str(exc))
            return
        self._state = "planning"
        try:
            if job.chaser is not None:
                measured: ChaserState | None = job.chaser
            else:
                measured = self.measured_chaser(cfg) if cfg["chaser_state_source"] == "measured" else None
        except RefusedInput as exc:
            self.answer(job, PlanStatus.REFUSED, str(exc))
            return
        feedback = (lambda progress: self._goals.feedback(job, progress)) if job.kind == "goal" else None
        try:
            outcome = live.plan(job, cfg, measured, serving=lambda: self._active, feedback=feedback)
        except FFPlannerError as exc:
            self.answer(job, outcome_of(exc).status, str(exc))
            return
        messages = self.out.publish(outcome, cfg, job.request_id, self.chaser, self._active)
        self.plans_done += 1
        self.answer(job, outcome.plan.status, outcome.plan.status_text, plan=outcome.plan, extra=outcome.values, messages=messages)
        if cfg["output_dir"]:
            self.out.write_later(outcome.plan, cfg["output_dir"], self.chaser)

    def answer(self, job: Job, status: PlanStatus, text: str, **kwargs: Any) -> None:
        """The job's one answer (``Outputs.answer``: plan, extra, messages, record)."""
        self.out.answer(job, status, text, self.config()["inertial_frame"], **kwargs)

    # -- diagnostics --------------------------------------------------------------------------
    def _heartbeat(self) -> None:
        """The 1 Hz status (``ros.heartbeat``)."""
        with self.queue.wake:
            active, dropped, kept = self._active, dict(self._dropped), dict(self._kept_before_active)
        cfg, now = self.config(), self.now_s()
        beat = Beat(
            state=self._state,
            lifecycle=self.lifecycle_state(),
            model_error=self._model_error,
            active=active,
            dropped=dropped,
            kept=kept,
            stale=stale_inputs(cfg, self._received, now),
            last_status=self.out.last["status"],
            queued=self.queue.queued(),
            plans=self.plans_done,
            received_age_s={topic: now - t for topic, t in self._received.items()},
        )
        self.out.diagnose(*heartbeat(beat))

    # -- shutdown -----------------------------------------------------------------------------
    def shutdown(self, timeout_s: float = 120.0) -> bool:
        """Stop the worker: cancel a running solve and join the thread. An NLP build cannot
        be interrupted (about 11 s), so this waits for it. Returns False if the worker is
        still running after ``timeout_s``."""
        self._stop.set()
        if self.live is not None:
            self.live.cancel()
            if self.live.service is not None:
                self.live.service.close()
        self._goals.refuse_all("the node is shutting down")
        with self.queue.wake:
            self.queue.wake.notify_all()
        self._worker.join(timeout=timeout_s)
        self.out.close()
        return not self._worker.is_alive()

    def destroy_node(self) -> None:
        self._goals.destroy()
        super().destroy_node()

    def idle(self) -> bool:
        """True when nothing runs and nothing is due (an estimate held back by the replan
        period does not count; a rebuild after a structural change does)."""
        with self.queue.wake:
            if self._state != "idle" or not self.queue.empty_locked() or self._structure_stale():
                return False
            cfg, now = self.config(), self.now_s()
            period = self.live.replan_period_s(cfg, now) if self.live is not None else float(cfg["min_replan_period_s"])
            return not self.queue.estimate_due_locked(now, period)


def main(argv: Sequence[str] | None = None) -> int:
    # rclpy's own handlers (SIGINT and SIGTERM) shut the context down from C: a Python handler
    # for SIGTERM never ran while the executor waited with no timer due
    rclpy.init(args=list(argv) if argv is not None else sys.argv, signal_handler_options=SignalHandlerOptions.ALL)
    node = FFPlannerNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # a signal shut the context down while the executor was between two waits (rclpy
        # then fails to make its wait set instead of raising ExternalShutdownException)
        if rclpy.ok():
            raise
    finally:
        stopped = node.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    if not stopped:
        # the worker is stuck in native code; leaving the interpreter under it would abort
        sys.stderr.flush()
        os._exit(1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
