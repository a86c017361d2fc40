"""``ff-planner-node``: the ff_planner ROS 2 planning service (node name ``ff_planner``).

The node validates and converts messages at the door (``validate``: a core
``TargetEstimate``), builds the core request (``convert``), and hands it to one worker thread
that plans through the core's one door (``ff_planner.service.PlanningService``); CasADi
releases the GIL while IPOPT runs, so subscriptions,
parameter services and diagnostics keep answering during a solve. Nothing symbolic is built
per request: the chaser model and the NLPs are built once (at start-up, on the worker) and
rebuilt only when a structural parameter changes.

Queueing: action goals (``~/plan_capture``) come first, the newest winning: a new goal
supersedes one waiting and stops one running at its next solver iteration (both end ABORTED
with ``STATUS_SUPERSEDED``); a cancelled goal ends CANCELED within ``GOAL_CANCEL_GRACE_S``.
Every goal is accepted (``wait_for_server()`` returning means a goal is taken), rejected only
once the node shuts down: one that comes while the node configures or activates (autostart,
or a lifecycle manager's transition under way) waits for it and is planned once active; one
the node cannot plan (not active and no transition under way, configure failed) ends ABORTED
with ``STATUS_REFUSED`` and the reason.
Explicit PlanRequests are answered in arrival order, each with exactly one PlanResult
(refusals included); target estimates go to a one-slot mailbox where the newest replaces one
not yet started (latest wins: the replaced one is answered ``STATUS_SUPERSEDED`` on
``~/plan_result``), at most one per ``min_replan_period_s``. Inputs that come before the node
is active (the subscriptions exist from start-up with autostart, and during configure and
activate) are dropped and counted per topic; the heartbeat says so at WARN ("configuring;
dropped before active: target/odometry 12, joint_states 40") until the node is active, and a
PlanRequest among them is answered ``STATUS_REFUSED`` ("the node is not active yet ...").
"""

from __future__ import annotations

import collections
import dataclasses
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError  # type: ignore[import-not-found]  # compiled, no stubs
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.expand_topic_name import expand_topic_name
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.validate_full_topic_name import validate_full_topic_name
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from ff_planner.chaser_state import ChaserState
from ff_planner.errors import FFPlannerError, RefusedInput
from ff_planner.latency import LatencyAllowance
from ff_planner.model import Chaser, load_chaser
from ff_planner.paths import resolve_repo_path, source_tree
from ff_planner.plan import Plan
from ff_planner.plots import plot_plan
from ff_planner.progress import Progress
from ff_planner.request import TargetEstimate
from ff_planner.ros import convert
from ff_planner.ros.params import SPECS, NodeConfig, ParamSpec, defaults, descriptor, scenario_parameters, validate_changes
from ff_planner.ros.status import diagnostic_level
from ff_planner.ros.throttle import RefusalThrottle
from ff_planner.ros.validate import check_chaser_state, check_odometry, check_request, goal_changes, goal_has_chaser
from ff_planner.scenario import load_scenario
from ff_planner.service import FINISH_MARGIN_S, WINDOW_STEP1_STARTS, PlannerSettings, PlanningService
from ff_planner.status import PlanStatus
from ff_planner.tracking import Executing, Schedule, join_jump, join_request
from ff_planner.window import live_horizon_s
from ff_planner_msgs.action import PlanCapture
from ff_planner_msgs.msg import MomentumDiagnostics, PlanRequest, PlanResult

__all__ = ["FFPlannerNode", "main", "ESTIMATE_QOS", "RESULT_QOS", "LATCHED_QOS"]

ESTIMATE_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
"""Best effort: matches both best-effort and reliable estimate publishers."""
REQUEST_QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
RESULT_QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
"""Reliable, deep enough for a burst of requests."""
JOIN_JUMP_RAD = 1e-6
JOIN_JUMP_RAD_S = 1e-4
"""A tracking re-plan whose first point is further than this from the executing trajectory at
the join is not published (issue #10: continuous joins)."""
GOAL_CANCEL_GRACE_S = 0.5
"""A cancelled goal whose plan has not stopped this long after the cancel (an NLP build, a
verification under way) ends CANCELED anyway; what the worker finishes later is dropped."""
REFUSAL_REPORT_PERIOD_S = 1.0
"""At most one WARN (log and /diagnostics) per kind of refusal per this period; PlanResults
still answer every request."""
FEEDBACK_PERIOD_S = 0.05
"""At most one action feedback per this period within a stage (each stage's start is sent)."""
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Transient local: late subscribers (RViz, Foxglove, a controller) get the last plan."""


_WORKER_STATES = ("planning", "building the NLPs")
"""The states the worker sets while it handles a job (the lifecycle callbacks set the others)."""


@dataclass
class _Answer:
    """What a goal's execute callback returns to the client."""

    status: PlanStatus
    text: str
    plan: Plan | None = None
    messages: tuple[JointTrajectory, MultiDOFJointTrajectory, MomentumDiagnostics] | None = None


@dataclass
class _Job:
    """One input waiting for the worker: a validated estimate, or a refusal to answer.
    A goal's job also carries its own chaser start and parameter overrides, its goal handle
    and the future its execute callback awaits."""

    kind: Literal["request", "estimate", "goal"]
    estimate: TargetEstimate | None
    request: PlanRequest | Any | None = None
    refusal: str | None = None
    chaser: ChaserState | None = None
    cfg: NodeConfig | None = None
    goal: ServerGoalHandle | None = None
    future: Future | None = None
    stop: threading.Event = dataclasses.field(default_factory=threading.Event)
    superseded: bool = False
    started: bool = False
    model_checked: bool = False
    """The checks that need the chaser model were made (a goal that came before configure
    loaded it is checked when the worker takes it)."""
    last_feedback: tuple[str, float] = ("", -float("inf"))
    _resolve_lock: threading.Lock = dataclasses.field(default_factory=threading.Lock)

    def resolve(self, answer: _Answer) -> bool:
        """Give a goal its answer; only the first answer counts (False for a later one)."""
        with self._resolve_lock:
            if self.future is None or self.future.done() or self.future.cancelled():
                return False
            self.future.set_result(answer)
            return True

    @property
    def request_id(self) -> str:
        return self.request.request_id if self.request is not None else ""

    @property
    def age_s(self) -> float:
        return self.estimate.age_s if self.estimate is not None else 0.0


class FFPlannerNode(LifecycleNode):
    """Node ``ff_planner``, a managed (lifecycle) node: target estimates, plan requests and
    action goals in, trajectories out.

    - **configure** validates the parameters (start-up values too, as a change at run time
      would be), loads the chaser and builds the NLPs; a bad value fails it with the reason
      (the node stays unconfigured, the value can be changed and configure tried again);
    - **activate** serves the inputs and the goal that waited for it; **deactivate**
      unsubscribes, stops a running plan, answers what was queued and publishes no more
      trajectories; **cleanup** drops the chaser and the NLPs; **shutdown** stops the worker.
    - ``autostart`` (default true): the node configures and activates itself at start-up, on
      its worker thread (the executor keeps answering meanwhile), for users without a
      lifecycle manager.
    - The action server exists from start-up and accepts every goal (see the module text);
      the inputs are subscribed while active and while a transition towards it is under way
      (from start-up with autostart): what comes before active is dropped and counted.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("ff_planner", **kwargs)
        initial = defaults()
        self._startup_refusals: dict[str, str] = {}
        """Start-up values rclpy itself refused (wrong type, out of range), by name: configure
        fails on them until the parameter is set to a good value."""
        for spec in SPECS:
            self._declare(spec, initial[spec.name])
        self._cfg_lock = threading.Lock()
        self._cfg = NodeConfig({s.name: self.get_parameter(s.name).value for s in SPECS})
        self.chaser: Chaser | None = None
        self._model_error = ""
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._pub_traj = self.create_publisher(JointTrajectory, "~/joint_trajectory", LATCHED_QOS)
        self._pub_base = self.create_publisher(MultiDOFJointTrajectory, "~/base_trajectory", LATCHED_QOS)
        self._pub_momentum = self.create_publisher(MomentumDiagnostics, "~/momentum", LATCHED_QOS)
        self._pub_result = self.create_publisher(PlanResult, "~/plan_result", RESULT_QOS)
        self._pub_markers = self.create_publisher(MarkerArray, "~/markers", LATCHED_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._pub_execute: Any = None
        """Created the first time a plan is executed (``execute``), on ``execute_topic``."""
        self._status_name = convert.status_name(self.get_fully_qualified_name())
        self._throttle = RefusalThrottle(REFUSAL_REPORT_PERIOD_S)
        self._received: dict[str, float] = {}
        """Input topic -> node time of the last message that passed the door (staleness)."""
        self._inputs: list[Any] = []
        """The subscriptions: while active, and while a transition towards active is under way
        (what arrives then is dropped and counted in ``_dropped``)."""
        self._active = False
        self._autostarting = bool(self._cfg["autostart"])
        """The autostart's configure and activate are still to come or under way."""
        self._awaiting_active = self._autostarting
        """A transition towards active is under way (autostart, configuring, activating): a
        goal waits for it instead of being refused (guarded by ``_wake``)."""
        self._dropped: collections.Counter[str] = collections.Counter()
        """Input topic -> messages dropped because the node was not active (reset on activate)."""
        self._kept_before_active: collections.Counter[str] = collections.Counter()
        """Chaser-state topic -> messages received while not active: kept, not dropped (a
        goal queued meanwhile starts from the newest; reset on activate)."""
        self._chaser_lock = threading.Lock()
        self._joint_states: JointState | None = None
        self._chaser_odometry: Odometry | None = None
        """The latest chaser state messages, checked together when a plan starts."""
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # the heartbeat beats on the steady clock: under use_sim_time a ROS-time timer never
        # fires while the /clock stands still, and a simulator that holds its clock until the
        # planner says "idle" (ff-planner-sim) waited forever when it had missed the one beat
        # sent on becoming idle (a fresh-clone test_sim_loop: its process came up after the
        # node's NLPs had loaded from the cache in 8.4 s)
        self.create_timer(1.0, self._heartbeat, clock=self._steady)

        self._jobs: collections.deque[_Job] = collections.deque()
        self._goal: _Job | None = None
        """The newest goal, not yet started."""
        self._running_goal: _Job | None = None
        self._goal_jobs: dict[bytes, _Job] = {}
        """Every goal whose execute callback awaits its answer, by goal id."""
        self._action = ActionServer(
            self,
            PlanCapture,
            "~/plan_capture",
            execute_callback=self._execute_goal,
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
        )
        self._latest_estimate: _Job | None = None
        self._last_estimate_plan = -float("inf")
        self._wake = threading.Condition()
        self._stop = threading.Event()
        self._state = "unconfigured"
        self._last = {"status": "none", "message": "no plan yet"}
        self.service: PlanningService | None = None
        self._service_structure: tuple[Any, ...] | None = None
        self._rebuild_failed: tuple[Any, ...] | None = None
        """The structure an eager rebuild (``_rebuild_now``) failed for: not tried again."""
        self._warm_plan: Plan | None = None
        """The last solved plan of the current service structure: an estimate's warm start."""
        self._executing: Schedule | None = None
        """The trajectories published for the approach under way (node clock): what a tracking
        re-plan joins."""
        self._latency = LatencyAllowance(self._cfg["latency_allowance_s"], learn=self._cfg["learn_latency_allowance"])
        self.plans_done = 0
        if self._autostarting:
            self._subscribe()  # the inputs exist from start-up: what comes before active is counted
        self._worker = threading.Thread(target=self._run, name="ff_planner_worker", daemon=True)
        self._worker.start()

    def _declare(self, spec: ParamSpec, default: Any) -> None:
        """Declare one parameter. A start-up value of the wrong type or out of range is not
        taken (the default is, and configure fails naming it); an integer given for a double
        (``tf_min_s: 1`` in a YAML file) is taken as that double."""
        override = self._parameter_overrides.get(spec.name)
        if override is not None and spec.kind == "double" and override.type_ == Parameter.Type.INTEGER:
            self._parameter_overrides[spec.name] = Parameter(spec.name, value=float(override.value))
        if override is not None and spec.kind == "double[]" and override.type_ == Parameter.Type.INTEGER_ARRAY:
            self._parameter_overrides[spec.name] = Parameter(spec.name, value=[float(v) for v in override.value])
        try:
            self.declare_parameter(spec.name, default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            self.declare_parameter(spec.name, default, descriptor(spec), ignore_override=True)
            value = self._parameter_overrides[spec.name].value
            self._startup_refusals[spec.name] = f"{spec.name}: the start-up value {value!r} is refused ({exc})"

    # -- lifecycle ----------------------------------------------------------------------------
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
        if reason is None:
            self.chaser = chaser
            try:
                self._ensure_service(cfg)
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
        with self._wake:
            self._active = True
            self._awaiting_active = False
            dropped, self._dropped = self._dropped, collections.Counter()
            self._kept_before_active = collections.Counter()
            self._wake.notify()
        if dropped:
            self.get_logger().warn(f"dropped before active: {_counts(dropped)}")
        with self._wake:
            if self._state not in _WORKER_STATES:  # an eager rebuild under way keeps its state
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
        if self.service is not None:
            self.service.close()
        if self._pub_execute is not None:
            self.destroy_publisher(self._pub_execute)
            self._pub_execute = None
        self.chaser, self.service, self._service_structure, self._rebuild_failed = None, None, None, None
        self._warm_plan, self._executing = None, None

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:  # noqa: ARG002
        """Stop serving and stop the worker (it is not waited for here)."""
        self._stop_serving("the node is shutting down")
        self._stop.set()
        if self.service is not None:
            self.service.close()
        with self._wake:
            self._wake.notify_all()
        self._state = "finalized"
        return TransitionCallbackReturn.SUCCESS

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
        with self._wake:
            self._awaiting_active = True
        self._subscribe()

    def _settle(self, state: str) -> None:
        """Not active, and no transition towards it under way (now in lifecycle ``state``):
        unsubscribe and answer a waiting goal with the reason."""
        with self._wake:
            self._awaiting_active = False
        self._stop_serving(self._not_active_reason(state))

    def _not_active_reason(self, state: str | None = None) -> str:
        """Why an input is not planned while the node is not active (lifecycle ``state``,
        else the current one), with configure's failure if it failed."""
        if self._stop.is_set():
            return "the node is shutting down"
        label = state or self.lifecycle_state()
        if self._awaiting_active:
            return f"the node is not active yet (lifecycle state: {label})"
        why = f"the node is not active (lifecycle state: {label})"
        return f"{why}: {self._model_error}" if self._model_error else why

    def _stop_serving(self, why: str) -> None:
        """Inactive from here: unsubscribe, answer what waits, stop the running plan."""
        with self._wake:  # a goal arriving now is queued before (and answered here) or refused
            self._active = False
            self._awaiting_active = False
        for sub in self._inputs:
            self.destroy_subscription(sub)
        self._inputs = []
        self._drain(why)

    def _drain(self, why: str) -> None:
        """Answer every queued input (``why``) and stop the running plan."""
        with self._wake:
            jobs, self._jobs = list(self._jobs), collections.deque()
            waiting = [j for j in (self._goal, self._latest_estimate) if j is not None]
            self._goal, self._latest_estimate = None, None
            running = self._running_goal
        for job in jobs + waiting:
            if job.kind != "estimate":
                self._answer(job, PlanStatus.REFUSED, why)
        if running is not None:
            running.stop.set()
            running.resolve(_Answer(PlanStatus.REFUSED, why))
        if self.service is not None:
            self.service.cancel()

    # -- parameters ---------------------------------------------------------------------------
    def config(self) -> NodeConfig:
        with self._cfg_lock:
            return self._cfg

    def _n_arm(self) -> int | None:
        """The chaser's arm joints (None before configure: not checked then)."""
        return self.chaser.n_arm if self.chaser else None

    def _frames(self) -> set[str] | None:
        return {f.name for f in self.chaser.model.frames} if self.chaser else None

    def _validate_parameters(self, params: list) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        frozen = self.lifecycle_state() != "unconfigured"
        reason = validate_changes(self.config().values, changes, n_arm=self._n_arm(), frames=self._frames(), frozen=frozen)
        if reason is None and isinstance(changes.get("execute_topic"), str):
            reason = self._topic_problem("execute_topic", changes["execute_topic"])
        if reason:
            self.get_logger().warn(f"parameter change refused: {reason}")
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply_parameters(self, params: list) -> None:
        # Called after a whole accepted batch is stored: swap the snapshot in one step.
        with self._cfg_lock:
            values = dict(self._cfg.values)
            values.update({p.name: p.value for p in params})
            self._cfg = NodeConfig(values)
        for p in params:
            self._startup_refusals.pop(p.name, None)
        with self._wake:
            self._wake.notify()

    # -- inputs -------------------------------------------------------------------------------
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _check(self, msg: Odometry, where: str) -> TargetEstimate:
        cfg = self.config()
        estimate = check_odometry(
            msg,
            inertial_frame=cfg["inertial_frame"],
            now_s=self._now_s(),
            max_age_s=cfg["max_estimate_age_s"],
            max_spin_rate_deg_s=cfg["max_spin_rate_deg_s"],
            where=where,
            max_distance_m=cfg["max_target_distance_m"],
            max_speed_mps=cfg["max_target_speed_mps"],
        )
        for w in estimate.warnings:
            if self._throttle.admit(w) is not None:
                self.get_logger().warn(w)
        return estimate

    def _refused(self, what: str, reason: str) -> None:
        """One refusal: a WARN in the log and on /diagnostics, at most one per kind per
        ``REFUSAL_REPORT_PERIOD_S`` (saying how many of the kind were held back)."""
        held = self._throttle.admit(reason)
        if held is None:
            return
        more = f" ({held} more of this kind in the last {REFUSAL_REPORT_PERIOD_S:g} s)" if held else ""
        self._diagnose(DiagnosticStatus.WARN, f"{what} refused: {reason}{more}", {"refused": reason, "suppressed": str(held)})
        self.get_logger().warn(f"{what} refused: {reason}{more}")

    def _dropping(self, topic: str) -> bool:
        """True (and counted) if a message on ``topic`` is dropped: the node is not active."""
        with self._wake:
            if self._active:
                return False
            self._dropped[topic] += 1
        return True

    def _on_estimate(self, msg: Odometry) -> None:
        if self._dropping("target/odometry"):
            return
        cfg = self.config()
        if not cfg["plan_on_estimate"]:
            return
        try:
            job = _Job("estimate", self._check(msg, "target/odometry"))
        except RefusedInput as exc:
            self._refused("estimate", str(exc))
            return
        self._received["target/odometry"] = self._now_s()
        with self._wake:
            replaced, self._latest_estimate = self._latest_estimate, job  # latest wins over one not yet started
            self._wake.notify()
        if replaced is not None:
            self._answer(replaced, PlanStatus.SUPERSEDED, "a newer estimate replaced this one before it was planned")

    def _on_joint_states(self, msg: JointState) -> None:
        # the chaser's state is kept even before the node is active (counted as held, not
        # planned on): a goal queued while configuring is planned from it once active
        self._holding_before_active("joint_states")
        with self._chaser_lock:
            self._joint_states = msg
        self._received["joint_states"] = self._now_s()

    def _on_chaser_odometry(self, msg: Odometry) -> None:
        self._holding_before_active("chaser/odometry")
        with self._chaser_lock:
            self._chaser_odometry = msg
        self._received["chaser/odometry"] = self._now_s()

    def _holding_before_active(self, topic: str) -> None:
        """Count a chaser-state message received while the node is not active (kept: the
        newest is what a goal queued meanwhile starts from)."""
        with self._wake:
            if not self._active:
                self._kept_before_active[topic] += 1

    def measured_chaser(self, cfg: NodeConfig) -> ChaserState:
        """The measured chaser from the latest joint_states and chaser/odometry (checked
        now); raises RefusedInput with the reason."""
        with self._chaser_lock:
            joints, odom = self._joint_states, self._chaser_odometry
        return self._chaser_state(joints, odom, cfg)

    def _chaser_state(self, joints: JointState | None, odom: Odometry | None, cfg: NodeConfig) -> ChaserState:
        """``joints`` and ``odom`` checked now as the chaser's state (``check_chaser_state``);
        raises RefusedInput with the reason."""
        if self.chaser is None:
            raise RefusedInput(self._model_error)
        return check_chaser_state(
            joints,
            odom,
            self.chaser,
            inertial_frame=cfg["inertial_frame"],
            now_s=self._now_s(),
            max_age_s=cfg["max_chaser_state_age_s"],
            max_spin_rate_deg_s=cfg["max_spin_rate_deg_s"],
        )

    def _on_request(self, msg: PlanRequest) -> None:
        if self._dropping("plan_request"):  # still answered: every PlanRequest gets one PlanResult
            self._answer(_Job("request", None, request=msg), PlanStatus.REFUSED, self._not_active_reason(), record=False)
            return
        try:
            check_request(msg)
            job = _Job("request", self._check(msg.target, "plan_request.target"), request=msg)
        except RefusedInput as exc:
            job = _Job("request", None, request=msg, refusal=str(exc))
        with self._wake:
            self._jobs.append(job)
            self._wake.notify()

    # -- action -------------------------------------------------------------------------------
    def _on_goal(self, goal: PlanCapture.Goal) -> GoalResponse:  # noqa: ARG002 - every goal is answered, refusals too
        """Accept every goal (a bad one, or one the node cannot plan while not active, is
        answered with the reason); reject (without a reason) only once the node shuts down."""
        return GoalResponse.REJECT if self._stop.is_set() else GoalResponse.ACCEPT

    def _goal_job(self, handle: ServerGoalHandle) -> _Job:
        """A goal, checked at the door like a PlanRequest: refused (with the reason) or with
        its estimate, its chaser start (if it brings one) and its overrides applied to a
        snapshot of the parameters (validated as a parameter change would be)."""
        goal = handle.request
        job = _Job("goal", None, request=goal, goal=handle)
        try:
            check_request(goal, "plan_capture")
            cfg = self.config()
            changes = goal_changes(goal)
            if changes:
                reason = validate_changes(cfg.values, changes, n_arm=self._n_arm(), frames=self._frames())
                if reason:
                    raise RefusedInput(f"plan_capture: {reason}")
                cfg = NodeConfig({**cfg.values, **changes})
            job.cfg = cfg
            job.estimate = self._check(goal.target, "plan_capture.target")
            if self.chaser is not None:
                self._check_goal_model(job)
        except RefusedInput as exc:
            job.refusal = str(exc)
        return job

    def _check_goal_model(self, job: _Job) -> None:
        """The goal's checks that need the chaser model: its overrides against the arm and the
        frames, its own chaser start. Raises RefusedInput with the reason."""
        goal: Any = job.request
        cfg = job.cfg or self.config()
        job.model_checked = True
        changes = goal_changes(goal)
        if changes:
            reason = validate_changes(cfg.values, changes, n_arm=self._n_arm(), frames=self._frames())
            if reason:
                raise RefusedInput(f"plan_capture: {reason}")
        if goal_has_chaser(goal):
            try:
                job.chaser = self._chaser_state(goal.chaser_joints, goal.chaser_base, cfg)
            except RefusedInput as exc:
                raise RefusedInput(f"plan_capture: chaser_joints / chaser_base: {exc}") from exc

    async def _execute_goal(self, handle: ServerGoalHandle) -> PlanCapture.Result:
        """Queue the goal for the worker (the newest goal wins) and await its answer; the
        executor keeps spinning meanwhile (the awaited future wakes it when answered)."""
        try:
            job = self._goal_job(handle)
        except Exception as exc:  # noqa: BLE001 - a bug must not take the node down
            job = _Job("goal", None, request=handle.request, goal=handle, refusal=f"internal error: {exc!r}")
        future = Future(executor=self.executor)
        future.add_done_callback(lambda _f: None)  # an answer from the worker thread wakes the executor
        job.future = future
        key = bytes(handle.goal_id.uuid)
        if handle.is_cancel_requested:
            job.resolve(_Answer(PlanStatus.CANCELLED, "cancelled before it was planned"))
        elif not self._serving():
            self._answer(job, PlanStatus.REFUSED, self._not_active_reason(), record=False)
        else:
            self._goal_jobs[key] = job
            # said before the worker can see the job: "queued" is always the first feedback
            self._feedback(job, Progress("queued", 0, float("nan"), 0.0))
            waiting = running = None
            with self._wake:  # checked again with the queue: a transition may have ended meanwhile
                queued = self._serving()
                if queued:
                    waiting, self._goal = self._goal, job
                    running = self._running_goal
                    self._wake.notify()
            if not queued:
                self._answer(job, PlanStatus.REFUSED, self._not_active_reason(), record=False)
            if waiting is not None:
                waiting.superseded = True
                waiting.stop.set()
                waiting.resolve(_Answer(PlanStatus.SUPERSEDED, "a newer goal replaced this one before it was planned"))
            if running is not None:
                running.superseded = True
                running.stop.set()  # its solve stops at the next iteration; the worker answers it
        answer: _Answer = await future
        self._goal_jobs.pop(key, None)
        return self._goal_result(handle, job, answer)

    def _serving(self) -> bool:
        """Goals are queued: the node is active, or a transition towards active is under way
        (they wait for it); otherwise they are answered at once with the reason."""
        return (self._active or self._awaiting_active) and not self._stop.is_set()

    def _goal_result(self, handle: ServerGoalHandle, job: _Job, answer: _Answer) -> PlanCapture.Result:
        result = convert.capture_result(answer.status, answer.text, answer.plan, answer.messages)
        if answer.status is PlanStatus.SOLVED:
            handle.succeed()
        elif answer.status is PlanStatus.CANCELLED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        self.get_logger().info(f"goal {job.request_id or '(no id)'}: {answer.status}: {answer.text}")
        return result

    def _on_cancel(self, handle: ServerGoalHandle) -> CancelResponse:
        """Accept every cancel: a waiting goal is dropped, a running one stops at its next
        solver iteration; either way it ends CANCELED within ``GOAL_CANCEL_GRACE_S``."""
        job = self._goal_jobs.get(bytes(handle.goal_id.uuid))
        if job is None:  # its execute callback has not run yet: it sees the cancel itself
            return CancelResponse.ACCEPT
        job.stop.set()
        with self._wake:
            started = job.started
            if self._goal is job:
                self._goal = None
        answer = _Answer(PlanStatus.CANCELLED, "cancelled " + ("while it was planned" if started else "before it was planned"))
        # answered from a timer, after the server has moved the goal to CANCELING
        self._one_shot(GOAL_CANCEL_GRACE_S if started else 0.01, lambda: job.resolve(answer))
        return CancelResponse.ACCEPT

    def _one_shot(self, delay_s: float, fn: Callable[[], object]) -> None:
        """Run ``fn`` once on the executor after ``delay_s`` of wall time (steady clock: it
        fires even when the node's clock is a paused /clock)."""
        holder: dict[str, Any] = {}

        def fire() -> None:
            timer = holder.pop("timer", None)
            if timer is None:
                return
            timer.cancel()
            self.destroy_timer(timer)
            fn()

        holder["timer"] = self.create_timer(delay_s, fire, clock=self._steady)

    def _feedback(self, job: _Job, progress: Progress) -> None:
        """One PlanCapture feedback: each stage's start, then at most one per
        ``FEEDBACK_PERIOD_S`` (called on the worker, inside IPOPT's iteration callback)."""
        if job.goal is None:
            return
        now = time.monotonic()
        stage, last = job.last_feedback
        if progress.stage == stage and now - last < FEEDBACK_PERIOD_S:
            return
        job.last_feedback = (progress.stage, now)
        job.goal.publish_feedback(
            PlanCapture.Feedback(
                stage=progress.stage,
                iteration=int(progress.iteration),
                elapsed_s=float(progress.elapsed_s),
                objective=float(progress.objective) if math.isfinite(progress.objective) else 0.0,
            )
        )

    # -- worker -------------------------------------------------------------------------------
    def _run(self) -> None:
        if self.config()["autostart"]:
            self._autostart()
        while not self._stop.is_set():
            job: _Job | None = None
            try:
                with self._wake:
                    job = self._take_job()
                    stale = job is None and self._structure_stale()
                    if job is None and not stale:
                        self._wake.wait(timeout=0.2)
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
                        self._answer(job, PlanStatus.ERROR, f"internal error: {exc!r}")
                    except Exception as again:  # noqa: BLE001
                        self.get_logger().error(f"answering failed too: {again!r}")
                        job.resolve(_Answer(PlanStatus.ERROR, f"internal error: {exc!r}"))
            finally:
                with self._wake:
                    if self._state in _WORKER_STATES:  # a transition meanwhile has set its own state
                        self._state = "idle" if self._active else self.lifecycle_state()
                    self._running_goal = None

    def _structure_stale(self) -> bool:
        """A structural parameter changed since the planner was built (configured nodes only)."""
        structure = self.config().structure()
        return self.service is not None and self.chaser is not None and structure not in (self._service_structure, self._rebuild_failed)

    def _rebuild_now(self) -> None:
        """Build what a structural change needs (``_ensure_service``) at once, on the worker
        while no plan waits: measured, the 24-node NLP's build took 15 s on the next plan's
        latency path when it was left to the plan (a fresh clone's evicted cache entry)."""
        cfg = self.config()
        try:
            self._ensure_service(cfg)
        except Exception as exc:  # noqa: BLE001 - any failure: not again for this structure (a plan still tries), no busy loop
            self._rebuild_failed = cfg.structure()
            self.get_logger().warn(f"the planner was not rebuilt after the parameter change: {exc!r}")

    def _take_job(self) -> _Job | None:
        if not self._active:
            return None
        goal = self._goal
        if goal is not None:
            self._goal = None
            goal.started = True
            self._running_goal = goal
            return goal
        if self._jobs:
            return self._jobs.popleft()
        if self._latest_estimate is not None and self._holding(self.config(), self._now_s()):
            self._latest_estimate = None  # contact is too near for another re-plan: the executing one goes on
            return None
        if self._estimate_due():
            job, self._latest_estimate = self._latest_estimate, None
            self._last_estimate_plan = self._now_s()
            return job
        return None

    def _estimate_due(self) -> bool:
        """An estimate waits and its replan period has passed (on the node's clock: sim time
        when replaying a bag): ``1 / tracking_rate_hz`` while tracking, else
        ``min_replan_period_s``."""
        if self._latest_estimate is None:
            return False
        cfg, now = self.config(), self._now_s()
        period = 1.0 / cfg["tracking_rate_hz"] if self._tracking(cfg, now) else cfg["min_replan_period_s"]
        return now - self._last_estimate_plan >= period

    def _ensure_service(self, cfg: NodeConfig) -> PlanningService:
        """The planning service for ``cfg``: built once (NLPs included), reconfigured when a
        structural parameter changed (only what changed is rebuilt)."""
        if self.chaser is None:
            raise FFPlannerError(self._model_error)
        settings = PlannerSettings(method=cfg["collocation_method"], nodes=cfg["collocation_nodes"], step1_nodes=cfg["step1_nodes"])
        if self._stop.is_set():  # shutting down: do not start another (uninterruptible) build
            raise FFPlannerError("the node is shutting down")
        if self.service is None:
            self._state = "building the NLPs"
            service = PlanningService(self.chaser, settings, progress=lambda text: self.get_logger().info(text))
            self.service = service
            service.warm_up()
        elif self._service_structure != cfg.structure():
            self._state = "building the NLPs"
            self._warm_plan = None
            self._executing = None
            self.service.reconfigure(settings, grasp_frame=cfg["grasp_frame"])
        self._service_structure = cfg.structure()
        self._rebuild_failed = None
        if self.service is None:
            raise FFPlannerError("the node was cleaned up while the planner was built")
        return self.service

    def _handle(self, job: _Job) -> None:
        cfg = job.cfg or self.config()
        if job.stop.is_set():
            self._answer(job, PlanStatus.CANCELLED, "cancelled before it was planned")
            return
        if job.kind == "goal" and job.refusal is None and not job.model_checked:
            try:
                self._check_goal_model(job)  # it came before configure loaded the model
            except RefusedInput as exc:
                job.refusal = str(exc)
        if job.refusal is not None or job.estimate is None:
            self._answer(job, PlanStatus.REFUSED, job.refusal or "no estimate")
            return
        try:
            service = self._ensure_service(cfg)
        except FFPlannerError as exc:
            self._answer(job, PlanStatus.ERROR, str(exc))
            return
        estimate = job.estimate
        try:
            if job.chaser is not None:
                measured: ChaserState | None = job.chaser
            else:
                measured = self.measured_chaser(cfg) if cfg["chaser_state_source"] == "measured" else None
        except RefusedInput as exc:
            self._answer(job, PlanStatus.REFUSED, str(exc))
            return
        begun = self._now_s()
        self._latency.configure(cfg["latency_allowance_s"], cfg["learn_latency_allowance"], cfg["max_latency_allowance_s"])
        allowance = self._latency.allowance_s()
        executing = self._executing if job.kind == "estimate" and self._tracking(cfg, begun) else None
        pending = self._pending(cfg, begun, allowance) if job.kind == "estimate" and executing is None else None
        late = threading.Event()

        def stop_at(start: float) -> Callable[[], bool]:
            """The solve's stop: a goal's cancel, or the plan can no longer be ready before
            ``start`` (then answered LATE at once)."""

            def stop() -> bool:
                if job.kind == "goal" and job.stop.is_set():
                    return True
                if self._now_s() > start - _finish_margin(allowance):
                    late.set()
                    return True
                return False

            return stop

        warm: Plan | None
        mode = "window"
        t_ref = begun  # the window search's time base (its own below)
        try:
            body = convert.target_body(cfg, job.request)
            common: dict[str, Any] = dict(
                name=job.request_id or ("tracking" if executing is not None else "estimate"),
                time_limit_s=cfg["solver_time_limit_s"],
                max_refined_nodes=cfg["max_refined_nodes"],
                tolerances=convert.verify_tolerances(cfg),
                progress=(lambda progress: self._feedback(job, progress)) if job.kind == "goal" else None,
            )
            if executing is not None:
                mode = "tracking"
                if measured is None:
                    raise RefusedInput("tracking re-plans need chaser_state_source: measured (the base is not known otherwise)")
                start_s = max(begun + allowance, executing.latest.start_s)
                base = convert.capture_request(cfg, service.chaser, body, estimate, start_s)
                join = join_request(service.chaser, base, executing, measured, start_s, base.target_state, convert.tracking_settings(cfg))
                request, warm = join.request, join.warm_start
                self._log_planning(job, estimate, start_s, begun, f", joining the trajectory ending at {executing.end_s:.3f} s")
                plan = service.plan(request, warm_start=warm, should_stop=stop_at(start_s), max_starts=WINDOW_STEP1_STARTS, **common)
            elif pending is not None:
                # a newer estimate of the window already published: the same start, warm from its plan
                mode = "same window"
                start_s = pending.start_s
                request = convert.capture_request(cfg, service.chaser, body, estimate, start_s, measured)
                if measured is None and pending.plan.chaser_start is not None:
                    # the assumed chaser coasted to this start in the window's plan: the same here
                    request = dataclasses.replace(request, q0=np.asarray(pending.plan.chaser_start.q0, dtype=float))
                self._log_planning(job, estimate, start_s, begun, ", the published window again")
                warm = pending.plan if cfg["warm_start"] else None
                plan = service.plan(request, warm_start=warm, should_stop=stop_at(start_s), max_starts=WINDOW_STEP1_STARTS, **common)
            elif cfg["capture_window_s"] > 0:
                # the search's time base: now for the measured chaser (propagated from its stamp);
                # for the assumed one, the earliest start, where it is as the parameters assume
                # (pre-loaded, arm at rest) and from where it coasts
                t_ref = max(begun, estimate.stamp_s, measured.stamp_s if measured is not None else -math.inf)
                if measured is None:
                    t_ref = max(t_ref, estimate.stamp_s + float(cfg["start_delay_s"]))
                request = convert.capture_request(cfg, service.chaser, body, estimate, t_ref, measured)
                earliest = max(0.0, estimate.stamp_s + float(cfg["start_delay_s"]) - t_ref)
                horizon = live_horizon_s(request, cfg["capture_window_s"])
                self._log_planning(job, estimate, t_ref + earliest, begun, f", searching the capture window up to {horizon:.1f} s later")
                plan = service.plan_window(
                    request,
                    earliest_start_s=earliest,
                    horizon_s=horizon,
                    clock=lambda: self._now_s() - t_ref,
                    lead_s=allowance,
                    finish_s=_finish_margin(allowance),
                    warm_start=self._warm_plan if cfg["warm_start"] and job.kind == "estimate" else None,
                    should_stop=job.stop.is_set if job.kind == "goal" else None,
                    **common,
                )
                start_s = t_ref + plan.start_offset_s
            else:
                mode = "fixed start"
                start_s = convert.start_time_s(estimate, cfg, begun + allowance, measured)
                request = convert.capture_request(cfg, service.chaser, body, estimate, start_s, measured)
                warm = self._warm_plan if cfg["warm_start"] and job.kind == "estimate" else None
                self._log_planning(job, estimate, start_s, begun, "")
                plan = service.plan(request, warm_start=warm, should_stop=stop_at(start_s), max_starts=WINDOW_STEP1_STARTS, **common)
        except FFPlannerError as exc:
            self._answer(job, PlanStatus.REFUSED, str(exc))
            return
        ready = self._now_s()
        if late.is_set() and not plan.solved:
            plan = dataclasses.replace(
                plan,
                status=PlanStatus.LATE,
                status_text=f"stopped {ready - begun:.2f} s after it was begun: it could no longer be ready before its start "
                f"at {start_s:.3f} s (latency allowance {allowance:.2f} s)",
            )
        # only solved plans teach the allowance (ff_planner.latency), on the node's clock, and
        # not a stretched approach's (a long manoeuvre planned far ahead of its start: the
        # allowance is for the near ones) nor a re-plan of one
        stretched = plan.stretched or (mode == "same window" and pending is not None and pending.plan.stretched)
        if plan.solved and not stretched:
            attempts = (plan.window or {}).get("attempts") or []
            attempt_begun = attempts[-1].get("clock_begun_s") if attempts else None
            self._latency.record(ready - (t_ref + float(attempt_begun)) if attempt_begun is not None else ready - begun)
        values = {
            "start_in_s": f"{start_s - ready:.3f}",
            "latency_allowance_s": f"{allowance:.3f}",
            "tracking": str(executing is not None),
            "mode": mode,
            "start_offset_s": f"{plan.start_offset_s:.3f}",
        }
        if plan.solved and executing is not None:
            jump_q, jump_v = join_jump(plan, executing, start_s)
            values.update(join_jump_rad=f"{jump_q:.2e}", join_jump_rad_s=f"{jump_v:.2e}")
            if jump_q > JOIN_JUMP_RAD or jump_v > JOIN_JUMP_RAD_S:
                plan = dataclasses.replace(
                    plan,
                    status=PlanStatus.VERIFICATION_FAILED,
                    status_text=f"the re-plan jumps at the join: {jump_q:.2e} rad, {jump_v:.2e} rad/s "
                    f"(at most {JOIN_JUMP_RAD} rad, {JOIN_JUMP_RAD_S} rad/s)",
                )
        if plan.solved and ready > start_s:
            plan = dataclasses.replace(
                plan,
                status=PlanStatus.LATE,
                status_text=f"solved and verified {ready - begun:.2f} s after it was begun, {ready - start_s:.2f} s after its "
                f"start: not published (latency allowance {allowance:.2f} s, now {self._latency.allowance_s():.2f} s)",
            )
        if job.stop.is_set():
            if plan.status is PlanStatus.CANCELLED or plan.solved:
                why = "replaced by a newer goal" if job.superseded else "cancelled"
                when = "after it was solved: not published" if plan.solved else f"while it was planned ({plan.status_text})"
                plan = dataclasses.replace(
                    plan, status=PlanStatus.SUPERSEDED if job.superseded else PlanStatus.CANCELLED, status_text=f"{why} {when}"
                )
        stamp = convert.to_time(start_s)
        frame = cfg["inertial_frame"]
        messages = None
        if plan.solved and not self._active:
            plan = dataclasses.replace(plan, status=PlanStatus.CANCELLED, status_text="solved after the node was deactivated: not published")
        if plan.solved:
            self._warm_plan = plan
            sent = Executing(plan, start_s)
            # a tracking re-plan joins the schedule; a window's (re-)plan replaces what waits
            self._executing = executing.then(sent, ready) if executing is not None else Schedule((sent,))
            messages = (
                convert.joint_trajectory(plan, stamp, frame, cfg["trajectory_point_period_s"], cfg["trajectory_include_effort"]),
                convert.base_trajectory(plan, stamp, frame),
                convert.momentum_diagnostics(plan, stamp, frame, job.request_id),
            )
            self._pub_traj.publish(messages[0])
            self._pub_base.publish(messages[1])
            self._pub_momentum.publish(messages[2])
            self._pub_markers.publish(convert.markers(plan, stamp, frame, self.chaser))
            if cfg["execute"]:
                try:
                    self._send_to_controller(messages[0], cfg)
                except Exception as exc:  # noqa: BLE001 - published, verified: the answer stays the plan's
                    self.get_logger().error(f"execute: the trajectory could not be sent to {cfg['execute_topic']}: {exc}")
        elif self._active:
            self._pub_markers.publish(convert.failed_markers(plan.status, plan.status_text, self.get_clock().now().to_msg(), frame))
        self.plans_done += 1
        if cfg["output_dir"]:
            try:
                self._write_plan(plan, cfg)
            except Exception as exc:  # noqa: BLE001 - the plan stands; its files could not be written
                self.get_logger().error(f"output_dir: the plan could not be written: {exc}")
        self._answer(job, plan.status, plan.status_text, plan=plan, extra=values, messages=messages)

    def _send_to_controller(self, trajectory: JointTrajectory, cfg: NodeConfig) -> None:
        """``execute``: the trajectory also goes to the controller's topic (reliable,
        volatile: a controller must not start an old plan when it connects late)."""
        if self._pub_execute is None:
            self._pub_execute = self.create_publisher(JointTrajectory, cfg["execute_topic"], 10)
            self.get_logger().info(f"execute: trajectories go to {self._pub_execute.topic_name}")
        self._pub_execute.publish(trajectory)

    def _log_planning(self, job: _Job, estimate: TargetEstimate, start_s: float, begun: float, how: str) -> None:
        self.get_logger().info(
            f"planning {job.request_id or 'an estimate'} stamped {estimate.stamp_s:.3f} s "
            f"(spin {np.degrees(np.linalg.norm(estimate.angular_velocity)):.3f} deg/s): start at {start_s:.3f} s, "
            f"{start_s - begun:.2f} s ahead{how}"
        )

    def _pending(self, cfg: NodeConfig, now_s: float, allowance_s: float) -> Executing | None:
        """The published plan whose start is still far enough ahead to plan it again from a
        newer estimate (at least the latency allowance), when capture windows are on."""
        if cfg["capture_window_s"] <= 0 or self._executing is None:
            return None
        latest = self._executing.latest
        return latest if latest.start_s >= now_s + allowance_s + _finish_margin(allowance_s) else None

    def _tracking(self, cfg: NodeConfig, now_s: float) -> bool:
        """A published trajectory is executing (or about to) and tracking is on."""
        return cfg["tracking_rate_hz"] > 0 and self._executing is not None and now_s < self._executing.end_s

    def _holding(self, cfg: NodeConfig, now_s: float) -> bool:
        """No estimate is planned now: tracking, but too near contact for another re-plan
        (``tracking.min_horizon_s``); or, not tracking, a published window's plan starts
        within the latency allowance or is executing (it is not replaced: a new window is
        searched after its contact)."""
        schedule = self._executing
        if schedule is None or now_s >= schedule.end_s:
            return False
        allowance = self._latency.allowance_s()
        if self._tracking(cfg, now_s):
            join = max(now_s + allowance, schedule.latest.start_s)
            return schedule.end_s - join < cfg["tracking.min_horizon_s"]
        return cfg["capture_window_s"] > 0 and schedule.latest.start_s < now_s + allowance + _finish_margin(allowance)

    def _write_plan(self, plan: Plan, cfg: NodeConfig) -> None:
        # relative: to the source tree when running from one (``make demo``: out/), else to the
        # working directory (an installed share/ is no place to write)
        out = Path(cfg["output_dir"])
        if not out.is_absolute():
            out = (source_tree() or Path.cwd()) / out
        plan.save(out / "plan.json")
        plot_plan(plan, out / "plan.png", chaser=self.chaser)
        self.get_logger().info(f"wrote {out / 'plan.json'} and {out / 'plan.png'}")

    def _answer(
        self,
        job: _Job,
        status: PlanStatus,
        text: str,
        plan: Plan | None = None,
        extra: dict[str, str] | None = None,
        messages: tuple[JointTrajectory, MultiDOFJointTrajectory, MomentumDiagnostics] | None = None,
        record: bool = True,
    ) -> None:
        """One answer per outcome: a goal's result (through its future), else a PlanResult
        (requests; estimates that were planned or superseded); and one diagnostic status.
        ``record`` False: the heartbeat's last plan stays (an input refused because the node
        was not active says nothing about the planner)."""
        stamp = self.get_clock().now().to_msg()
        result = convert.plan_result(job.request_id, status, text, stamp, self.config()["inertial_frame"], plan=plan, estimate_age_s=job.age_s)
        if job.kind == "goal":
            job.resolve(_Answer(status, text, plan, messages))
        elif job.kind == "request" or plan is not None or status is PlanStatus.SUPERSEDED:
            self._pub_result.publish(result)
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
            self._last = {"status": str(status), "message": text}
        if status is PlanStatus.REFUSED and self._throttle.admit(text) is None:
            return  # answered (PlanResult, goal result), but not reported again this second
        self._diagnose(diagnostic_level(status), f"{status}: {text}", values)

    # -- diagnostics --------------------------------------------------------------------------
    def _diagnose(self, level: bytes, message: str, values: dict[str, str]) -> None:
        msg = DiagnosticArray(status=[convert.diagnostic_status(level, message, values, self._status_name)])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_diag.publish(msg)

    def _stale_inputs(self, cfg: NodeConfig, now_s: float) -> list[str]:
        """Inputs that were received and then stopped: older than their ``max_*_age_s``."""
        limits = {"target/odometry": cfg["max_estimate_age_s"]}
        if cfg["chaser_state_source"] == "measured":
            limits.update({"joint_states": cfg["max_chaser_state_age_s"], "chaser/odometry": cfg["max_chaser_state_age_s"]})
        return [
            f"{topic} {now_s - self._received[topic]:.1f} s ago"
            for topic, limit in limits.items()
            if topic in self._received and now_s - self._received[topic] > limit
        ]

    def _heartbeat(self) -> None:
        """The 1 Hz status: ERROR while configure has failed; WARN when the last plan did
        not succeed (its status's level), an input went stale, or inputs came while the node
        was not active (dropped, counted per topic until it is); else OK."""
        state = self._state
        lifecycle = self.lifecycle_state()
        with self._wake:
            queued = len(self._jobs) + (self._latest_estimate is not None) + (self._goal is not None)
            dropped = dict(self._dropped) if not self._active else {}
            kept = dict(self._kept_before_active) if not self._active else {}
        counts = {f"dropped {topic}": str(n) for topic, n in dropped.items()}
        counts.update({f"kept {topic}": str(n) for topic, n in kept.items()})
        said = f"dropped before active: {_counts(dropped)}" if dropped else ""
        if kept:
            said += ("; " if said else "") + f"chaser state kept for when active: {_counts(kept)}"
        if self._model_error:
            message = self._model_error + (f"; {said}" if said else "")
            self._diagnose(DiagnosticStatus.ERROR, message, {"state": "error", "lifecycle": lifecycle, **counts})
            return
        cfg, now = self.config(), self._now_s()
        stale = self._stale_inputs(cfg, now) if self._active else []
        last_level = diagnostic_level(PlanStatus(self._last["status"])) if self._last["status"] != "none" else DiagnosticStatus.OK
        level = max(last_level, DiagnosticStatus.WARN if stale or dropped else DiagnosticStatus.OK)
        message = (
            state + (f"; {said}" if said else "") + f"; last plan: {self._last['status']}" + (f"; stale input: {', '.join(stale)}" if stale else "")
        )
        values = {"state": state, "lifecycle": lifecycle, "queued": str(queued), "plans": str(self.plans_done), "last_status": self._last["status"]}
        values.update({f"{topic} age_s": f"{now - t:.2f}" for topic, t in self._received.items()})
        values.update(counts)
        self._diagnose(level, message, values)

    # -- shutdown -----------------------------------------------------------------------------
    def shutdown(self, timeout_s: float = 120.0) -> bool:
        """Stop the worker: cancel a running solve and join the thread. An NLP build cannot
        be interrupted (about 11 s), so this waits for it. Returns False if the worker is
        still running after ``timeout_s``."""
        self._stop.set()
        if self.service is not None:
            self.service.close()
        for job in list(self._goal_jobs.values()):
            job.stop.set()
            job.resolve(_Answer(PlanStatus.REFUSED, "the node is shutting down"))
        with self._wake:
            self._wake.notify_all()
        self._worker.join(timeout=timeout_s)
        return not self._worker.is_alive()

    def idle(self) -> bool:
        """True when nothing runs and nothing is due (an estimate held back by the replan
        period does not count; a rebuild after a structural change does)."""
        with self._wake:
            return self._state == "idle" and not self._jobs and not self._estimate_due() and not self._structure_stale()


def _counts(counts: dict[str, int]) -> str:
    """``target/odometry 12, joint_states 40``."""
    return ", ".join(f"{topic} {n}" for topic, n in counts.items())


def _finish_margin(allowance_s: float) -> float:
    """How long before its start a plan's solve is stopped (it could no longer be sampled,
    verified and sent in time), on the node's clock: ``FINISH_MARGIN_S``, and at most half the
    latency allowance (a simulator's clock running at a tenth of the wall clock, with a 0.3 s
    allowance, would otherwise stop every tracking re-plan at once), s."""
    return min(FINISH_MARGIN_S, 0.5 * allowance_s)


def main(argv: Sequence[str] | None = None) -> int:
    # rclpy's own handlers (SIGINT and SIGTERM) shut the context down from C: a Python handler
    # for SIGTERM (as before) never ran while the executor waited with no timer due (sim time
    # with no /clock publisher: the node ignored SIGTERM for good)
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
        # The worker is stuck in native code; leaving the interpreter under it would abort.
        sys.stderr.flush()
        os._exit(1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
