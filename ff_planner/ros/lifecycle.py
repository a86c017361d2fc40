"""The node's lifecycle transitions, and what is served in each state.

- **configure** validates the parameters (start-up values too, as a change at run time
  would be; a ``scenario_file``'s target and problem first), loads the chaser and builds the
  NLPs; a bad value fails it with the reason (the node stays unconfigured, the value can be
  changed and configure tried again);
- **activate** serves the inputs and the goal that waited for it; **deactivate**
  unsubscribes, stops a running plan, answers what was queued and publishes no more
  trajectories; **cleanup** drops the chaser and the NLPs; **shutdown** stops the worker.
- ``autostart`` (default true): the node configures and activates itself at start-up, on its
  worker thread (the executor keeps answering meanwhile), for users without a lifecycle
  manager.
- Goals are queued while the node is active or a transition towards it is under way (they
  wait for it); otherwise they are answered at once with the reason. The inputs are
  subscribed while active and while a transition towards it is under way: what comes before
  active is dropped and counted.

``PlannerLifecycleNode`` holds these; ``ff_planner.ros.node.FFPlannerNode`` derives from it
and provides the callbacks and attributes declared in its class body.
"""

from __future__ import annotations

import collections
import threading
from typing import TYPE_CHECKING, Any

from nav_msgs.msg import Odometry
from rclpy.expand_topic_name import expand_topic_name
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.validate_full_topic_name import validate_full_topic_name
from sensor_msgs.msg import JointState

from ff_planner.errors import FFPlannerError
from ff_planner.latency import LatencyAllowance
from ff_planner.model import Chaser, load_chaser
from ff_planner.online.jobs import Answer, JobQueue
from ff_planner.online.live import LivePlanner
from ff_planner.online.params import NodeConfig, defaults, scenario_parameters, validate_changes
from ff_planner.paths import resolve_repo_path
from ff_planner.ros.heartbeat import counts_text
from ff_planner.ros.outputs import Outputs
from ff_planner.ros.qos import ESTIMATE_QOS, REQUEST_QOS
from ff_planner.scenario import load_scenario
from ff_planner.status import PlanStatus
from ff_planner_msgs.msg import PlanRequest

if TYPE_CHECKING:
    from ff_planner.online.jobs import Job

__all__ = ["PlannerLifecycleNode", "WORKER_STATES"]

WORKER_STATES = ("planning", "building the NLPs")
"""The states the worker sets while it handles a job (the transitions set the others)."""


class PlannerLifecycleNode(LifecycleNode):
    """The transitions of ``FFPlannerNode`` (module text)."""

    _state: str
    _active: bool
    _awaiting_active: bool
    _autostarting: bool
    _model_error: str
    _startup_refusals: dict[str, str]
    _dropped: collections.Counter[str]
    _kept_before_active: collections.Counter[str]
    _inputs: list[Any]
    _stop: threading.Event
    _latency: LatencyAllowance
    out: Outputs
    queue: JobQueue
    chaser: Chaser | None
    live: LivePlanner | None

    if TYPE_CHECKING:  # provided by FFPlannerNode

        def config(self) -> NodeConfig: ...
        def now_s(self) -> float: ...
        def answer(self, job: Job, status: PlanStatus, text: str, **kwargs: Any) -> None: ...
        def _heartbeat(self) -> None: ...
        def _building(self) -> None: ...
        def _on_estimate(self, msg: Odometry) -> None: ...
        def _on_request(self, msg: PlanRequest) -> None: ...
        def _on_joint_states(self, msg: JointState) -> None: ...
        def _on_chaser_odometry(self, msg: Odometry) -> None: ...

    def lifecycle_state(self) -> str:
        """The lifecycle state's label: unconfigured, inactive, active, finalized, or a
        transition's (configuring ...)."""
        return str(self._state_machine.current_state[1])

    def _autostart(self) -> None:
        try:
            if self.trigger_configure() == TransitionCallbackReturn.SUCCESS:
                self.trigger_activate()
        except Exception as exc:  # noqa: BLE001 - a lifecycle manager raced us: it is in charge
            self.get_logger().warn(f"autostart: {exc}")
        finally:
            self._autostarting = False
            if not self._active and not self._stop.is_set() and self.lifecycle_state() in ("unconfigured", "inactive"):
                self._settle(self.lifecycle_state())  # activate failed, or never came: answer a waiting goal

    def _topic_problem(self, name: str, value: str) -> str | None:
        """Why ``value`` is not a valid topic name for parameter ``name``, or None."""
        try:
            validate_full_topic_name(expand_topic_name(value, self.get_name(), self.get_namespace()))
        except Exception as exc:  # noqa: BLE001 - rclpy raises ValueError or its own kinds
            return f"{name} '{value}' is not a valid topic name: {exc}"
        return None

    def _startup_problem(self, cfg: NodeConfig, chaser: Chaser | None) -> str | None:
        if self._startup_refusals:
            return "; ".join(self._startup_refusals.values())
        topic = self._topic_problem("execute_topic", cfg["execute_topic"])
        if topic:
            return topic
        n_arm = chaser.n_arm if chaser is not None else None
        frames = {f.name for f in chaser.model.frames} if chaser is not None else None
        return validate_changes(defaults(), cfg.values, n_arm=n_arm, frames=frames, frozen=False)

    def _load_scenario_file(self, path: str) -> str | None:
        """Set the parameters a scenario file's target and problem give (``scenario_file``;
        ``params.scenario_parameters``), validated as any change; the reason it failed, or None."""
        if not path:
            return None
        try:
            values = scenario_parameters(load_scenario(resolve_repo_path(path)))
        except FFPlannerError as exc:
            return f"scenario_file: {exc}"
        # one batch, validated as a whole (a cylinder's 2 sizes would be refused against a box's 3)
        result = self.set_parameters_atomically([Parameter(name, value=value) for name, value in values.items()])
        if not result.successful:
            return f"scenario_file {path}: {result.reason}"
        self.get_logger().info(f"scenario_file {path}: set {len(values)} parameters (target and problem)")
        return None

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:  # noqa: ARG002
        """Validate the parameters, load the chaser, build the NLPs. Goals wait meanwhile and
        inputs are counted as dropped; a failure answers a waiting goal with its reason, and
        so does a success not followed by the autostart's activate (the node is inactive)."""
        self._state = "configuring"
        self._toward_active()
        reason = self._load_scenario_file(self.config()["scenario_file"])
        cfg = self.config()
        reason = reason or self._startup_problem(cfg, None)
        chaser = None
        if reason is None:
            try:
                chaser = load_chaser(cfg.urdf, cfg["root_joint"], cfg["grasp_frame"])
            except Exception as exc:  # noqa: BLE001 - any failure to load is a reason, not a crash (a non-UTF-8 file, ...)
                reason = f"model not loaded: {exc}"
        if reason is None:
            reason = self._startup_problem(cfg, chaser)
        if reason is None and chaser is not None:
            self.chaser = chaser
            live = LivePlanner(chaser, self.now_s, log=self.get_logger().info, progress=self.get_logger().info, latency=self._latency)
            self.live = live
            try:
                live.ensure_service(cfg, building=self._building)
            except Exception as exc:  # noqa: BLE001 - reported, the node stays unconfigured
                reason = f"planner not built: {exc}"
        if reason is not None:
            self._model_error = f"configure failed: {reason}"
            self._unload()
            self.get_logger().error(self._model_error)
            self._state = "unconfigured"
            self._settle("unconfigured")
            self._heartbeat()
            return TransitionCallbackReturn.FAILURE
        self._model_error = ""
        self._state = "inactive"
        if not self._autostarting:
            self._settle("inactive")
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition callback raised (rclpy swallows it): say so, drop what was loaded,
        and go back to unconfigured."""
        self._model_error = f"the {state.label} transition failed with an internal error (see the log)"
        self.get_logger().error(self._model_error)
        self._settle("unconfigured")
        self._unload()
        self._state = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:  # noqa: ARG002
        """Serve the inputs (subscribed if not yet) and the goal waiting for it; plans are
        published from now on."""
        self._toward_active()
        with self.queue.wake:
            self._active = True
            self._awaiting_active = False
            dropped, self._dropped = self._dropped, collections.Counter()
            self._kept_before_active = collections.Counter()
            self.queue.wake.notify()
        if dropped:
            self.get_logger().warn(f"dropped before active: {counts_text(dropped)}")
        with self.queue.wake:
            if self._state not in WORKER_STATES:  # an eager rebuild under way keeps its state
                self._state = "idle"
        if self.context.ok():
            self._heartbeat()  # say it now rather than at the next 1 Hz beat: the node is ready
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:  # noqa: ARG002
        """Unsubscribe, stop a running plan (nothing more is published), answer what waits."""
        self._stop_serving("the node was deactivated")
        self._state = "inactive"
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:  # noqa: ARG002
        """Drop the chaser, the NLPs and the controller publisher (configure builds them again,
        from the parameters as they are then)."""
        self._unload()
        self._state = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def _unload(self) -> None:
        """Drop what configure loaded: the planning service (closed), the chaser, the
        controller publisher, the plans that referred to them."""
        if self.live is not None:
            self.live.close()
        self.out.drop_execute()
        self.chaser, self.live = None, None

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:  # noqa: ARG002
        """Stop serving and stop the worker (it is not waited for here)."""
        self._stop_serving("the node is shutting down")
        self._stop.set()
        if self.live is not None and self.live.service is not None:
            self.live.service.close()
        with self.queue.wake:
            self.queue.wake.notify_all()
        self._state = "finalized"
        return TransitionCallbackReturn.SUCCESS

    # -- what is served -----------------------------------------------------------------------
    def _subscribe(self) -> None:
        """Subscribe to the inputs (if not yet)."""
        if self._inputs:
            return
        self._inputs = [
            self.create_subscription(Odometry, "target/odometry", self._on_estimate, ESTIMATE_QOS),
            self.create_subscription(PlanRequest, "~/plan_request", self._on_request, REQUEST_QOS),
            self.create_subscription(JointState, "joint_states", self._on_joint_states, ESTIMATE_QOS),
            self.create_subscription(Odometry, "chaser/odometry", self._on_chaser_odometry, ESTIMATE_QOS),
        ]

    def _toward_active(self) -> None:
        """A transition towards active begins (configure, activate): goals wait for it, and
        the inputs are subscribed so that what arrives meanwhile is counted."""
        with self.queue.wake:
            self._awaiting_active = True
        self._subscribe()

    def _settle(self, state: str) -> None:
        """Not active, and no transition towards it under way (now in lifecycle ``state``):
        unsubscribe and answer a waiting goal with the reason."""
        with self.queue.wake:
            self._awaiting_active = False
        self._stop_serving(self.not_active_reason(state))

    def not_active_reason(self, state: str | None = None) -> str:
        """Why an input is not planned while the node is not active (lifecycle ``state``,
        else the current one), with configure's failure if it failed."""
        if self._stop.is_set():
            return "the node is shutting down"
        label = state or self.lifecycle_state()
        if self._awaiting_active:
            return f"the node is not active yet (lifecycle state: {label})"
        why = f"the node is not active (lifecycle state: {label})"
        return f"{why}: {self._model_error}" if self._model_error else why

    def serving(self) -> bool:
        """Goals are queued: the node is active, or a transition towards active is under way."""
        return (self._active or self._awaiting_active) and not self._stop.is_set()

    def _stop_serving(self, why: str) -> None:
        """Inactive from here: unsubscribe, answer what waits, stop the running plan."""
        with self.queue.wake:  # a goal arriving now is queued before (and answered here) or refused
            self._active = False
            self._awaiting_active = False
        for sub in self._inputs:
            self.destroy_subscription(sub)
        self._inputs = []
        jobs, running = self.queue.drain()
        for job in jobs:
            if job.kind != "estimate":
                self.answer(job, PlanStatus.REFUSED, why)
        if running is not None:
            running.stop.set()
            running.resolve(Answer(PlanStatus.REFUSED, why))
        if self.live is not None:
            self.live.cancel()
