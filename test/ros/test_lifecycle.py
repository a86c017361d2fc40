"""ff_planner is a managed node: its transitions through the lifecycle services, start-up
parameter validation (refused with the reason, re-configurable after a fix), parameters
that change only while unconfigured, and /diagnostics: the status named after the node, its
level, refusals throttled."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy_helpers import paper_sc_odometry, ros_context, spin_until

from ff_planner.ros.convert import status_name
from ff_planner.ros.node import RESULT_QOS, FFPlannerNode
from ff_planner_msgs.msg import PlanRequest, PlanResult

LEAD_S = 20.0


@dataclass
class Rig:
    ctx: Context
    executor: SingleThreadedExecutor
    node: FFPlannerNode
    probe: Node
    diagnostics: list[DiagnosticArray]
    results: list[PlanResult]

    def spin(self, done, timeout_s: float = 60.0) -> bool:
        return spin_until(self.executor, done, timeout_s)

    def call(self, srv_type, name: str, request):
        client = self.probe.create_client(srv_type, name)
        assert self.spin(client.service_is_ready, 10), f"{name} not offered"
        future = client.call_async(request)
        assert self.spin(future.done, 120), f"{name} did not answer"
        self.probe.destroy_client(client)
        return future.result()

    def transition(self, transition_id: int) -> bool:
        return self.call(ChangeState, "/ff_planner/change_state", ChangeState.Request(transition=Transition(id=transition_id))).success

    def state(self) -> str:
        return self.call(GetState, "/ff_planner/get_state", GetState.Request()).current_state.label

    def statuses(self) -> list[DiagnosticStatus]:
        return [s for d in self.diagnostics for s in d.status]

    def last_heartbeat(self) -> DiagnosticStatus:
        beats = [s for s in self.statuses() if any(kv.key == "lifecycle" for kv in s.values)]
        assert beats, "no heartbeat"
        return beats[-1]

    def heartbeat_saying(self, text: str, timeout_s: float = 10.0) -> DiagnosticStatus:
        """The first lifecycle heartbeat whose message contains ``text`` (spinning until one
        arrives): the periodic heartbeat can come after the one a transition published, so
        the last one received need not be it (a CI run saw 'unconfigured; last plan: none')."""

        def saying() -> list[DiagnosticStatus]:
            return [s for s in self.statuses() if any(kv.key == "lifecycle" for kv in s.values) and text in s.message]

        assert self.spin(lambda: bool(saying()), timeout_s), f"no heartbeat says {text!r}; the last: {self.last_heartbeat().message!r}"
        return saying()[0]

    def set(self, **values: object) -> list:
        return self.node.set_parameters([Parameter(k, value=v) for k, v in values.items()])


@pytest.fixture
def rig(request: pytest.FixtureRequest) -> Iterator[Rig]:
    overrides = {"autostart": False, "chaser_state_source": "assumed", "start_delay_s": LEAD_S, "learn_latency_allowance": False}
    overrides.update(getattr(request, "param", {}))
    with ros_context() as (ctx, executor):
        node = FFPlannerNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        probe = Node("lifecycle_probe", context=ctx)
        diagnostics: list[DiagnosticArray] = []
        results: list[PlanResult] = []
        probe.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 100)
        probe.create_subscription(PlanResult, "/ff_planner/plan_result", results.append, RESULT_QOS)
        executor.add_node(node)
        executor.add_node(probe)
        try:
            yield Rig(ctx, executor, node, probe, diagnostics, results)
        finally:
            node.shutdown()
            node.destroy_node()
            probe.destroy_node()


def _inputs(node: Node) -> set[str]:
    """The topics this node itself subscribes to (not the graph's: other tests' nodes may share it)."""
    return {sub.topic_name for sub in node.subscriptions}


def _estimate(node: Node) -> Odometry:
    return paper_sc_odometry(node.get_clock().now().to_msg(), LEAD_S)


@pytest.mark.slow
def test_transitions_configure_activate_deactivate_cleanup_shutdown(rig: Rig) -> None:
    node, probe = rig.node, rig.probe
    # autostart false: nothing happens until asked
    assert rig.spin(lambda: bool(rig.diagnostics), 10)
    assert rig.state() == "unconfigured"
    assert not _inputs(node) & {"/target/odometry", "/ff_planner/plan_request"} and node.service is None
    assert rig.transition(Transition.TRANSITION_CONFIGURE)
    assert rig.state() == "inactive" and node.service is not None and node.service.ready
    assert "/ff_planner/plan_request" not in _inputs(node)  # configured, not yet serving
    assert rig.transition(Transition.TRANSITION_ACTIVATE)
    assert rig.state() == "active"
    assert {"/target/odometry", "/ff_planner/plan_request", "/joint_states", "/chaser/odometry"} <= _inputs(node)
    assert rig.spin(node.idle, 10)
    requests = probe.create_publisher(PlanRequest, "/ff_planner/plan_request", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    assert rig.spin(lambda: requests.get_subscription_count() >= 1, 10)
    requests.publish(PlanRequest(request_id="active", target=_estimate(probe)))
    assert rig.spin(lambda: any(r.request_id == "active" for r in rig.results), 120)
    assert next(r for r in rig.results if r.request_id == "active").status == PlanResult.STATUS_SOLVED
    # deactivate: the inputs are gone, nothing is planned
    assert rig.transition(Transition.TRANSITION_DEACTIVATE)
    assert rig.state() == "inactive"
    assert rig.spin(lambda: "/ff_planner/plan_request" not in _inputs(node), 10)
    assert not _inputs(node) & {"/target/odometry", "/ff_planner/plan_request", "/joint_states", "/chaser/odometry"}
    # cleanup drops the NLPs; configure builds them again
    assert rig.transition(Transition.TRANSITION_CLEANUP)
    assert rig.state() == "unconfigured" and node.service is None and node.chaser is None
    assert rig.transition(Transition.TRANSITION_CONFIGURE)
    assert rig.transition(Transition.TRANSITION_ACTIVATE)
    assert rig.spin(lambda: requests.get_subscription_count() >= 1, 10)
    requests.publish(PlanRequest(request_id="again", target=_estimate(probe)))
    assert rig.spin(lambda: any(r.request_id == "again" for r in rig.results), 120)
    assert next(r for r in rig.results if r.request_id == "again").status == PlanResult.STATUS_SOLVED
    assert rig.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert rig.state() == "finalized"
    assert "/ff_planner/plan_request" not in _inputs(node)


@pytest.mark.parametrize("rig", [{"tf_min_s": 50.0, "tf_max_s": 10.0}], indirect=True)
@pytest.mark.slow
def test_a_bad_start_up_value_fails_configure_with_the_reason_and_can_be_fixed(rig: Rig) -> None:
    assert not rig.transition(Transition.TRANSITION_CONFIGURE)
    assert rig.state() == "unconfigured"
    beat = rig.heartbeat_saying("tf_min_s (50.0) must be < tf_max_s (10.0)")
    assert beat.level == DiagnosticStatus.ERROR
    # fixed at run time (allowed while unconfigured), then configure succeeds
    assert all(r.successful for r in rig.set(tf_min_s=2.0))
    assert rig.transition(Transition.TRANSITION_CONFIGURE)
    assert rig.state() == "inactive"


@pytest.mark.parametrize(
    ("rig", "reason"),
    [
        ({"tf_min_s": "soon"}, "tf_min_s: the start-up value 'soon' is refused"),
        ({"nodes": 100000}, "nodes: the start-up value 100000 is refused"),
        ({"collocation_nodes": 100000}, "collocation_nodes: the start-up value 100000 is refused"),  # a deprecated name too
        ({"kappa1": 2.0, "kappa": [1.0, 0.02, 0.001]}, "kappa1 (deprecated: kappa[0]) is 2.0 but kappa[0] is 1.0"),
        ({"grasp_frame": "no_such_frame"}, "grasp frame 'no_such_frame' does not exist"),
        ({"target.inertia": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0]}, "target.inertia"),
        ({"robot_description_path": "/no/such.urdf"}, "model not loaded"),
        ({"robot_description_path": "/bin/ls"}, "model not loaded"),  # not even text: still a reason
        ({"execute_topic": "bad topic!"}, "is not a valid topic name"),
        ({"target.approach_axis_body": [1e-12, 0.0, 0.0]}, "finite non-zero vector"),
    ],
    indirect=["rig"],
)
def test_start_up_values_are_checked_like_changes(rig: Rig, reason: str) -> None:
    assert not rig.transition(Transition.TRANSITION_CONFIGURE)
    assert reason in rig.heartbeat_saying(reason).message


@pytest.mark.parametrize("rig", [{"tf_max_s": 30}], indirect=True)
@pytest.mark.slow
def test_an_integer_for_a_double_is_taken(rig: Rig) -> None:
    assert rig.node.get_parameter("tf_max_s").value == 30.0
    assert rig.transition(Transition.TRANSITION_CONFIGURE)


@pytest.mark.parametrize("rig", [{"tf_min_s": "soon"}], indirect=True)
@pytest.mark.slow
def test_a_refused_start_up_value_is_forgotten_once_set(rig: Rig) -> None:
    assert not rig.transition(Transition.TRANSITION_CONFIGURE)
    assert all(r.successful for r in rig.set(tf_min_s=1.5))
    assert rig.transition(Transition.TRANSITION_CONFIGURE)


@pytest.mark.slow
def test_load_time_parameters_change_only_while_unconfigured(rig: Rig) -> None:
    urdf = rig.node.get_parameter("robot_description_path").value
    assert all(r.successful for r in rig.set(robot_description_path=urdf))  # unconfigured: allowed
    assert rig.transition(Transition.TRANSITION_CONFIGURE)
    (refused,) = rig.set(robot_description_path="config/urdf/chaser_3d.urdf")
    assert not refused.successful and "only while the node is unconfigured" in refused.reason
    assert all(r.successful for r in rig.set(tf_max_s=40.0))  # others change as before
    assert rig.transition(Transition.TRANSITION_CLEANUP)
    assert all(r.successful for r in rig.set(robot_description_path=urdf))


@pytest.mark.slow
def test_the_status_is_named_after_the_node_and_refusals_are_throttled() -> None:
    with ros_context() as (ctx, executor):
        overrides = [Parameter("chaser_state_source", value="assumed"), Parameter("max_estimate_age_s", value=1.0)]
        node = FFPlannerNode(context=ctx, namespace="robot1", parameter_overrides=overrides)
        probe = Node("probe", context=ctx)
        got: list[DiagnosticArray] = []
        probe.create_subscription(DiagnosticArray, "/diagnostics", got.append, 200)
        pub = probe.create_publisher(Odometry, "/robot1/target/odometry", QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        executor.add_node(node)
        executor.add_node(probe)
        try:
            assert spin_until(executor, node.idle, 120)
            assert spin_until(executor, lambda: pub.get_subscription_count() >= 1, 10)
            name = status_name(node.get_fully_qualified_name())
            assert name == "robot1/ff_planner: planning"
            assert spin_until(executor, lambda: any(s.name == name for d in got for s in d.status), 5)
            n0 = len(got)
            bad = _estimate(probe)
            bad.header.frame_id = "map"  # the same refusal, 40 times within about 0.4 s
            for _ in range(40):
                pub.publish(bad)
                executor.spin_once(timeout_sec=0.01)
            spin_until(executor, lambda: False, 0.3)
            refusals = [s for d in got[n0:] for s in d.status if "refused" in s.message]
            assert 1 <= len(refusals) <= 2, [s.message for s in refusals]  # one per second at most
            assert all(s.name == name and s.level == DiagnosticStatus.WARN for s in refusals)
            # a good estimate, then none: the heartbeat warns when the stream goes stale
            pub.publish(_estimate(probe))
            assert spin_until(
                executor,
                lambda: any("stale input: target/odometry" in s.message and s.level == DiagnosticStatus.WARN for d in got for s in d.status),
                10,
            )
        finally:
            node.shutdown()
            node.destroy_node()
            probe.destroy_node()


def test_a_double_array_from_the_parameter_service_is_accepted(rig: Rig) -> None:
    """The set_parameters service hands a double array over as an array.array('d')."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue

    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[0.0, -1.5, 0.0])
    param = Parameter.from_parameter_msg(ParameterMsg(name="target.grasp_point_body", value=value))
    assert type(param.value).__name__ == "array"
    result = rig.node._validate_parameters([param])
    assert result.successful, result.reason
    text = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="x")
    bad = Parameter.from_parameter_msg(ParameterMsg(name="target.grasp_point_body", value=text))
    assert not rig.node._validate_parameters([bad]).successful


@pytest.mark.parametrize("rig", [{"kappa2": 0.05, "collocation_nodes": 24, "target.grasp_point": [0.0, -1.5, 0.0]}], indirect=True)
def test_deprecated_names_still_set_their_new_ones(rig: Rig) -> None:
    """Issue #24: the old node names work for one release, at start-up and at run time, and
    the old and the new name always read alike."""
    get = lambda name: list(v) if hasattr(v := rig.node.get_parameter(name).value, "__len__") else v  # noqa: E731
    assert get("kappa") == [1.0, 0.05, 0.001] and get("nodes") == 24 and get("target.grasp_point_body") == [0.0, -1.5, 0.0]
    assert get("kappa2") == 0.05 and get("kappa1") == 1.0  # the untouched elements read as the new name's
    assert all(r.successful for r in rig.set(kappa3=0.01))  # an old name at run time sets its new one
    assert get("kappa") == [1.0, 0.05, 0.01] and rig.node.config()["kappa"] == [1.0, 0.05, 0.01]
    assert all(r.successful for r in rig.set(nodes=26, kappa=[2.0, 0.0, 0.0]))  # a new name sets the old ones
    assert get("collocation_nodes") == 26 and (get("kappa1"), get("kappa3")) == (2.0, 0.0)
    (bad,) = rig.set(kappa1=-3.0)  # refused under the name given (its descriptor's range), nothing changes
    assert not bad.successful and "kappa1" in bad.reason and get("kappa") == [2.0, 0.0, 0.0]
    (bad,) = rig.set(kappa2="x")  # a value of the wrong type is not carried over: rclpy's own refusal
    assert not bad.successful and get("kappa") == [2.0, 0.0, 0.0]
    assert rig.transition(Transition.TRANSITION_CONFIGURE)


@pytest.mark.parametrize("rig", [{"scenario_file": "config/scenarios/paper_vega_rb.yaml"}], indirect=True)
@pytest.mark.slow
def test_a_scenario_file_sets_the_target_and_problem_at_configure(rig: Rig) -> None:
    # issue #24: a scenario that plans offline no longer has to be hand-translated into parameters
    assert rig.node.get_parameter("target.mass").value == 868.92  # the defaults until configure
    assert rig.transition(Transition.TRANSITION_CONFIGURE)
    get = lambda name: rig.node.get_parameter(name).value  # noqa: E731
    assert get("target.mass") == 999.6 and get("target.shape") == "cylinder"
    assert list(get("target.inertia"))[8] == pytest.approx(1228.47) and get("nodes") == 30 and list(get("kappa")) == [1.0, 0.02, 0.001]
    assert rig.node.config()["target.mass"] == 999.6  # the worker's snapshot too


@pytest.mark.parametrize("rig", [{"scenario_file": "/no/such/scenario.yaml"}], indirect=True)
def test_a_scenario_file_that_does_not_load_fails_configure_with_the_reason(rig: Rig) -> None:
    assert not rig.transition(Transition.TRANSITION_CONFIGURE)
    assert "scenario_file: /no/such/scenario.yaml: cannot read" in rig.heartbeat_saying("scenario_file").message
