"""The node's action server, ``~/plan_capture`` (``ff_planner_msgs/action/PlanCapture``).

Every goal is accepted (``wait_for_server()`` returning means a goal is taken) and rejected
only once the node shuts down. A goal is checked at the door like a PlanRequest, with its
parameter overrides validated against a snapshot of the parameters as a change would be, and
its own chaser start (if it brings one) checked with the chaser model. It is queued in the
worker's ``JobQueue`` (the newest goal wins: ``ff_planner.online.jobs``) and its execute
callback awaits the worker's answer; the executor keeps spinning meanwhile. A cancelled goal
ends CANCELED within ``GOAL_CANCEL_GRACE_S``; feedback is each stage's start, then at most one
per ``FEEDBACK_PERIOD_S``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.task import Future

from ff_planner.errors import RefusedInput
from ff_planner.online.jobs import Answer, Job
from ff_planner.online.params import NodeConfig, validate_changes
from ff_planner.progress import Progress
from ff_planner.ros import convert
from ff_planner.ros.validate import check_request, goal_changes, goal_has_chaser
from ff_planner.status import PlanStatus
from ff_planner_msgs.action import PlanCapture

if TYPE_CHECKING:
    from ff_planner.ros.node import FFPlannerNode

__all__ = ["GoalServer", "GOAL_CANCEL_GRACE_S", "FEEDBACK_PERIOD_S"]

GOAL_CANCEL_GRACE_S = 0.5
"""A cancelled goal whose plan has not stopped this long after the cancel (an NLP build, a
verification under way) ends CANCELED anyway; what the worker finishes later is dropped."""
FEEDBACK_PERIOD_S = 0.05
"""At most one action feedback per this period within a stage (each stage's start is sent)."""


class GoalServer:
    """``~/plan_capture`` on ``node`` (module text)."""

    def __init__(self, node: FFPlannerNode) -> None:
        self._node = node
        self._awaiting: dict[bytes, Job] = {}
        """Every goal whose execute callback awaits its answer, by goal id."""
        self._server = ActionServer(
            node,
            PlanCapture,
            "~/plan_capture",
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
        )

    def _on_goal(self, goal: PlanCapture.Goal) -> GoalResponse:  # noqa: ARG002 - every goal is answered, refusals too
        """Accept every goal (a bad one, or one the node cannot plan while not active, is
        answered with the reason); reject (without a reason) only once the node shuts down."""
        return GoalResponse.REJECT if self._node.stopping() else GoalResponse.ACCEPT

    def _job(self, handle: ServerGoalHandle) -> Job:
        """A goal, checked at the door like a PlanRequest: refused (with the reason) or with
        its estimate, its chaser start (if it brings one) and its overrides applied to a
        snapshot of the parameters (validated as a parameter change would be)."""
        node, goal = self._node, handle.request
        job = Job("goal", None, request=goal, goal=handle)
        try:
            check_request(goal, "plan_capture")
            cfg = node.config()
            changes = goal_changes(goal)
            if changes:
                reason = validate_changes(cfg.values, changes, n_arm=node.n_arm(), frames=node.frames())
                if reason:
                    raise RefusedInput(f"plan_capture: {reason}")
                cfg = NodeConfig({**cfg.values, **changes})
            job.cfg = cfg
            job.estimate = node.check_odometry(goal.target, "plan_capture.target")
            if node.chaser is not None:
                self.check_with_model(job)
        except RefusedInput as exc:
            job.refusal = str(exc)
        return job

    def check_with_model(self, job: Job) -> None:
        """The goal's checks that need the chaser model: its overrides against the arm and the
        frames, its own chaser start. Raises RefusedInput with the reason."""
        node, goal = self._node, job.request
        cfg = job.cfg or node.config()
        job.model_checked = True
        changes = goal_changes(goal)
        if changes:
            reason = validate_changes(cfg.values, changes, n_arm=node.n_arm(), frames=node.frames())
            if reason:
                raise RefusedInput(f"plan_capture: {reason}")
        if goal_has_chaser(goal):
            try:
                job.chaser = node.chaser_state(goal.chaser_joints, goal.chaser_base, cfg)
            except RefusedInput as exc:
                raise RefusedInput(f"plan_capture: chaser_joints / chaser_base: {exc}") from exc

    async def _execute(self, handle: ServerGoalHandle) -> PlanCapture.Result:
        """Queue the goal for the worker (the newest goal wins) and await its answer; the
        executor keeps spinning meanwhile (the awaited future wakes it when answered)."""
        node = self._node
        try:
            job = self._job(handle)
        except Exception as exc:  # noqa: BLE001 - a bug must not take the node down
            job = Job("goal", None, request=handle.request, goal=handle, refusal=f"internal error: {exc!r}")
        future = Future(executor=node.executor)
        future.add_done_callback(lambda _f: None)  # an answer from the worker thread wakes the executor
        job.future = future
        key = bytes(handle.goal_id.uuid)
        if handle.is_cancel_requested:
            job.resolve(Answer(PlanStatus.CANCELLED, "cancelled before it was planned"))
        elif not node.serving():
            node.answer(job, PlanStatus.REFUSED, node.not_active_reason(), record=False)
        else:
            self._awaiting[key] = job
            # said before the worker can see the job: "queued" is always the first feedback
            self.feedback(job, Progress("queued", 0, float("nan"), 0.0))
            with node.queue.wake:  # checked again with the queue: a transition may have ended meanwhile
                queued = node.serving()
                if queued:
                    node.queue.put_goal_locked(job)
            if not queued:
                node.answer(job, PlanStatus.REFUSED, node.not_active_reason(), record=False)
        answer: Answer = await future
        self._awaiting.pop(key, None)
        return self._result(handle, job, answer)

    def _result(self, handle: ServerGoalHandle, job: Job, answer: Answer) -> PlanCapture.Result:
        result = convert.capture_result(answer.status, answer.text, answer.plan, answer.messages)
        if answer.status is PlanStatus.SOLVED:
            handle.succeed()
        elif answer.status is PlanStatus.CANCELLED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        self._node.get_logger().info(f"goal {job.request_id or '(no id)'}: {answer.status}: {answer.text}")
        return result

    def _on_cancel(self, handle: ServerGoalHandle) -> CancelResponse:
        """Accept every cancel: a waiting goal is dropped, a running one stops at its next
        solver iteration; either way it ends CANCELED within ``GOAL_CANCEL_GRACE_S``."""
        job = self._awaiting.get(bytes(handle.goal_id.uuid))
        if job is None:  # its execute callback has not run yet: it sees the cancel itself
            return CancelResponse.ACCEPT
        job.stop.set()
        started = self._node.queue.withdraw_goal(job)
        answer = Answer(PlanStatus.CANCELLED, "cancelled " + ("while it was planned" if started else "before it was planned"))
        # answered from a timer, after the server has moved the goal to CANCELING
        self._one_shot(GOAL_CANCEL_GRACE_S if started else 0.01, lambda: job.resolve(answer))
        return CancelResponse.ACCEPT

    def _one_shot(self, delay_s: float, fn: Callable[[], object]) -> None:
        """Run ``fn`` once on the executor after ``delay_s`` of wall time (steady clock: it
        fires even when the node's clock is a paused /clock)."""
        node = self._node
        holder: dict[str, Any] = {}

        def fire() -> None:
            timer = holder.pop("timer", None)
            if timer is None:
                return
            timer.cancel()
            node.destroy_timer(timer)
            fn()

        holder["timer"] = node.create_timer(delay_s, fire, clock=node.steady_clock)

    def feedback(self, job: Job, progress: Progress) -> None:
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

    def refuse_all(self, why: str) -> None:
        """Answer every goal still awaited (the node shuts down)."""
        for job in list(self._awaiting.values()):
            job.stop.set()
            job.resolve(Answer(PlanStatus.REFUSED, why))

    def destroy(self) -> None:
        """Destroy the action server now (``Node.destroy_node`` leaves action servers to the
        garbage collector, which may run it after the context is shut down: a test session hung
        there in a collection during an unrelated YAML parse)."""
        self._server.destroy()
