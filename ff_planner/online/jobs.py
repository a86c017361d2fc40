"""The planning worker's queue: what waits to be planned, and in which order.

Three kinds of input wait here, each with its own rule:

- **action goals** come first, the newest winning: a new goal supersedes one waiting (it is
  answered ``SUPERSEDED`` at once) and stops one running at its next solver iteration (the
  worker answers it ``SUPERSEDED``);
- **plan requests** are answered in arrival order, every one (refusals included);
- **target estimates** go to a one-slot mailbox: the newest replaces one not yet started
  (the caller answers the replaced one ``SUPERSEDED``), and one is taken at most once per
  replan period (``period_s``: the tracking period while a trajectory executes, else the
  minimum replan period), unless the live planner holds (contact too near for a re-plan).

All of it is guarded by one condition variable, ``JobQueue.wake``, which the worker waits on
and every producer notifies; the ROS node also guards its own active flags with it, so that
"queued" and "active" are decided together. Times are on the node's clock, s.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import threading
from dataclasses import dataclass
from typing import Any, Literal

from ff_planner.chaser_state import ChaserState
from ff_planner.online.params import NodeConfig
from ff_planner.plan import Plan
from ff_planner.request import TargetEstimate
from ff_planner.status import PlanStatus

__all__ = ["Answer", "Job", "JobQueue", "SUPERSEDED_WAITING"]

SUPERSEDED_WAITING = "a newer goal replaced this one before it was planned"


@dataclass
class Answer:
    """What a goal's client is answered: the status, its text and, when solved, the plan and
    the messages it was published as (opaque here: the ROS layer's)."""

    status: PlanStatus
    text: str
    plan: Plan | None = None
    messages: Any = None


@dataclass
class Job:
    """One input waiting for the worker: a validated estimate, or a refusal to answer.

    A goal's job also carries its own chaser start and parameter snapshot (its overrides
    applied), its goal handle, and the future its caller awaits: anything with ``done()``,
    ``cancelled()`` and ``set_result()`` (an rclpy or a ``concurrent.futures`` future)."""

    kind: Literal["request", "estimate", "goal"]
    estimate: TargetEstimate | None
    request: Any = None
    refusal: str | None = None
    chaser: ChaserState | None = None
    cfg: NodeConfig | None = None
    goal: Any = None
    future: Any = None
    stop: threading.Event = dataclasses.field(default_factory=threading.Event)
    superseded: bool = False
    started: bool = False
    model_checked: bool = False
    """The checks that need the chaser model were made (a goal that came before configure
    loaded it is checked when the worker takes it)."""
    last_feedback: tuple[str, float] = ("", -math.inf)
    _resolve_lock: threading.Lock = dataclasses.field(default_factory=threading.Lock)

    def resolve(self, answer: Answer) -> bool:
        """Give a goal its answer; only the first answer counts (False for a later one, and
        for a job without a future)."""
        with self._resolve_lock:
            if self.future is None or self.future.done() or self.future.cancelled():
                return False
            self.future.set_result(answer)
            return True

    def supersede(self, text: str | None = None) -> None:
        """A newer goal replaced this one: it stops at its next solver iteration; with
        ``text`` (it had not started) it is answered ``SUPERSEDED`` at once."""
        self.superseded = True
        self.stop.set()
        if text is not None:
            self.resolve(Answer(PlanStatus.SUPERSEDED, text))

    @property
    def request_id(self) -> str:
        return str(self.request.request_id) if self.request is not None else ""

    @property
    def age_s(self) -> float:
        """The estimate's age when it passed the door, s (0 without an estimate)."""
        return self.estimate.age_s if self.estimate is not None else 0.0


class JobQueue:
    """Goals (newest wins), requests (in order) and the estimate mailbox (latest wins).

    The methods that say "under ``wake``" expect the caller to hold it (the worker decides
    and takes in one step); the others take it themselves."""

    def __init__(self) -> None:
        self.wake = threading.Condition()
        self._requests: collections.deque[Job] = collections.deque()
        self._goal: Job | None = None
        """The newest goal, not yet started."""
        self.running_goal: Job | None = None
        self._estimate: Job | None = None
        self._last_estimate_taken_s = -math.inf

    # -- producers ----------------------------------------------------------------------------
    def put_request(self, job: Job) -> None:
        with self.wake:
            self._requests.append(job)
            self.wake.notify()

    def put_estimate(self, job: Job) -> Job | None:
        """The newest estimate; returns the one it replaced before it was planned (for the
        caller to answer), or None."""
        with self.wake:
            replaced, self._estimate = self._estimate, job
            self.wake.notify()
        return replaced

    def put_goal_locked(self, job: Job) -> None:
        """Under ``wake``: ``job`` becomes the goal to plan next. A goal waiting is answered
        ``SUPERSEDED``; the running one is told to stop (the worker answers it)."""
        waiting, self._goal = self._goal, job
        running = self.running_goal
        self.wake.notify()
        if waiting is not None:
            waiting.supersede(SUPERSEDED_WAITING)
        if running is not None:
            running.supersede()

    def withdraw_goal(self, job: Job) -> bool:
        """A cancelled goal leaves the queue (if it still waits); returns whether it had been
        started."""
        with self.wake:
            if self._goal is job:
                self._goal = None
            return job.started

    # -- the worker ---------------------------------------------------------------------------
    def estimate_due_locked(self, now_s: float, period_s: float) -> bool:
        """Under ``wake``: an estimate waits and ``period_s`` has passed since one was taken."""
        return self._estimate is not None and now_s - self._last_estimate_taken_s >= period_s

    def take_locked(self, now_s: float, *, period_s: float, holding: bool) -> Job | None:
        """Under ``wake``: the next job: the goal, else the oldest request, else the estimate
        if due. With ``holding`` (contact too near for another re-plan) a waiting estimate is
        dropped unanswered: the executing trajectory goes on."""
        goal = self._goal
        if goal is not None:
            self._goal = None
            goal.started = True
            self.running_goal = goal
            return goal
        if self._requests:
            return self._requests.popleft()
        if self._estimate is not None and holding:
            self._estimate = None
            return None
        if self.estimate_due_locked(now_s, period_s):
            job, self._estimate = self._estimate, None
            self._last_estimate_taken_s = now_s
            return job
        return None

    def finished_locked(self) -> None:
        """Under ``wake``: the worker is done with its job."""
        self.running_goal = None

    # -- stopping -----------------------------------------------------------------------------
    def drain(self) -> tuple[list[Job], Job | None]:
        """Empty the queue: returns what waited (requests, the goal, the estimate) and the
        running goal (for the caller to answer and stop)."""
        with self.wake:
            jobs = list(self._requests) + [j for j in (self._goal, self._estimate) if j is not None]
            self._requests, self._goal, self._estimate = collections.deque(), None, None
            return jobs, self.running_goal

    @property
    def estimate_waiting(self) -> bool:
        """An estimate waits in the mailbox."""
        return self._estimate is not None

    def queued(self) -> int:
        with self.wake:
            return len(self._requests) + (self._estimate is not None) + (self._goal is not None)

    def empty_locked(self) -> bool:
        """Under ``wake``: no request and no goal waits (an estimate may)."""
        return not self._requests and self._goal is None
