"""The worker's queue without ROS (``ff_planner.online.jobs``): goals first and the newest
wins, requests in order, the estimate mailbox with its replan period and hold."""

from __future__ import annotations

import concurrent.futures

import numpy as np

from ff_planner.online.jobs import SUPERSEDED_WAITING, Answer, Job, JobQueue
from ff_planner.request import TargetEstimate
from ff_planner.status import PlanStatus


def _estimate(stamp_s: float = 0.0) -> TargetEstimate:
    return TargetEstimate(stamp_s, np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))


def _goal() -> Job:
    job = Job("goal", _estimate())
    job.future = concurrent.futures.Future()
    return job


def _take(q: JobQueue, now_s: float = 0.0, period_s: float = 0.0, holding: bool = False) -> Job | None:
    with q.wake:
        return q.take_locked(now_s, period_s=period_s, holding=holding)


def test_goals_come_first_then_requests_in_order_then_the_estimate() -> None:
    q = JobQueue()
    first, second = Job("request", _estimate()), Job("request", _estimate())
    q.put_request(first)
    q.put_request(second)
    q.put_estimate(Job("estimate", _estimate()))
    goal = _goal()
    with q.wake:
        q.put_goal_locked(goal)
    assert q.queued() == 4
    assert _take(q) is goal and goal.started and q.running_goal is goal
    assert [_take(q), _take(q)] == [first, second]
    last = _take(q)
    assert last is not None and last.kind == "estimate"
    assert _take(q) is None and q.queued() == 0


def test_a_newer_goal_supersedes_the_waiting_one_and_stops_the_running_one() -> None:
    q = JobQueue()
    running, waiting, newest = _goal(), _goal(), _goal()
    with q.wake:
        q.put_goal_locked(running)
    assert _take(q) is running
    with q.wake:
        q.put_goal_locked(waiting)
    # the running one is told to stop; the worker answers it
    assert running.stop.is_set() and running.superseded and not running.future.done()
    with q.wake:
        q.put_goal_locked(newest)
    answer = waiting.future.result(timeout=0)
    assert answer == Answer(PlanStatus.SUPERSEDED, SUPERSEDED_WAITING)
    assert waiting.stop.is_set() and not newest.stop.is_set()
    with q.wake:
        q.finished_locked()
    assert q.running_goal is None and _take(q) is newest


def test_a_goal_is_answered_once() -> None:
    goal = _goal()
    assert goal.resolve(Answer(PlanStatus.SOLVED, "first"))
    assert not goal.resolve(Answer(PlanStatus.ERROR, "second"))
    assert goal.future.result().text == "first"
    assert not Job("request", None).resolve(Answer(PlanStatus.SOLVED, "no future"))


def test_the_newest_estimate_replaces_one_not_started_and_waits_for_its_period() -> None:
    q = JobQueue()
    a, b = Job("estimate", _estimate(1.0)), Job("estimate", _estimate(2.0))
    assert q.put_estimate(a) is None
    assert q.put_estimate(b) is a  # the caller answers it SUPERSEDED
    assert _take(q, now_s=10.0, period_s=5.0) is b  # never taken before: due
    c = Job("estimate", _estimate(3.0))
    q.put_estimate(c)
    with q.wake:
        assert not q.estimate_due_locked(12.0, 5.0)
    assert _take(q, now_s=12.0, period_s=5.0) is None and q.estimate_waiting
    assert _take(q, now_s=15.0, period_s=5.0) is c


def test_holding_drops_the_waiting_estimate_but_not_requests() -> None:
    q = JobQueue()
    q.put_estimate(Job("estimate", _estimate()))
    request = Job("request", _estimate())
    q.put_request(request)
    assert _take(q, holding=True) is request
    assert _take(q, holding=True) is None
    assert not q.estimate_waiting and q.queued() == 0


def test_drain_returns_what_waited_and_the_running_goal() -> None:
    q = JobQueue()
    running = _goal()
    with q.wake:
        q.put_goal_locked(running)
    _take(q)
    request, estimate, goal = Job("request", None), Job("estimate", _estimate()), _goal()
    q.put_request(request)
    q.put_estimate(estimate)
    with q.wake:
        q.put_goal_locked(goal)
    waited, still_running = q.drain()
    assert set(map(id, waited)) == {id(request), id(estimate), id(goal)} and still_running is running
    assert q.queued() == 0 and _take(q) is None


def test_a_withdrawn_goal_says_whether_it_had_started() -> None:
    q = JobQueue()
    waiting = _goal()
    with q.wake:
        q.put_goal_locked(waiting)
    assert q.withdraw_goal(waiting) is False and _take(q) is None
    started = _goal()
    with q.wake:
        q.put_goal_locked(started)
    _take(q)
    assert q.withdraw_goal(started) is True
