"""One streaming-GNC session end to end: start ff-planner-node in its own process (its
defaults, output_dir and the given parameters), run a StreamingGnc client against it
for a while, check every trajectory it got (Session.failures: count, latency, start in
the future, the last one on the true chaser and grasp point, its plan file replayed), and
stop the node. What make demo and test_streaming_gnc run."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ff_planner.sim.gnc_truth import paper_truth
from ff_planner.sim.streaming_gnc import FIRST_ESTIMATE_AFTER_S, REPLAY_FILE_WAIT_S, Mode, StreamingGnc, TrajectoryCheck
from ff_planner_msgs.msg import PlanResult

__all__ = ["spin_checking", "Session", "run_session"]


def spin_checking(
    spin_once: Callable[[], None],
    gnc: StreamingGnc,
    *,
    want: int,
    timeout_s: float,
    replay_last: bool = True,
    alive: Callable[[], bool] = lambda: True,
) -> list[TrajectoryCheck]:
    """Spin (``spin_once``) until ``want`` complete trajectories have arrived or ``timeout_s``
    passed (or ``alive()`` says the planner is gone), then check them all: (i)-(ii) for each,
    (iii) for the last with ``replay_last`` (its plan file is waited for a few more seconds)."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and len(gnc.completed()) < want and alive():
        spin_once()
    done = gnc.completed()
    if replay_last and done and done[-1].plan_file is None:
        # the node writes the plan file after publishing the trajectory and before its
        # PlanResult; a long (stretched) plan's file and figure take seconds to write (a 55 s
        # plan was not matched within the 5 s waited before), so the file is read again until
        # it holds this plan (same t_f) or REPLAY_FILE_WAIT_S pass; and the plan's answer (a
        # solved PlanResult or goal result, which the node sends after the file) is waited for too
        last = done[-1]
        until = time.monotonic() + REPLAY_FILE_WAIT_S
        next_read = 0.0

        def answered() -> bool:
            return any(int(r.status) == PlanResult.STATUS_SOLVED for r in [*gnc.plan_results, *gnc.goal_results])

        while time.monotonic() < until and (last.plan_file is None or not answered()):
            spin_once()
            if last.plan_file is None and time.monotonic() >= next_read:
                next_read = time.monotonic() + 0.25
                data = gnc._snapshot(last.tf_s)
                if data is not None:
                    last.plan_file = data
    return [gnc.check(r, replay=replay_last and k == len(done) - 1) for k, r in enumerate(done)]


# -- a session against a node in its own process (the demo, the ROS test) -----------------------
@dataclass
class Session:
    """What one client run against a node measured (client times, s)."""

    mode: str
    phase_s: float
    staged: bool
    checks: list[TrajectoryCheck]
    latency_s: float
    """First trajectory's arrival minus the first estimate (or accepted goal) sent after the
    node was seen idle."""
    idle_seen_s: float | None
    first_estimate_after_idle_s: float | None
    trajectories: int
    estimates_sent: int
    goals_sent: int
    goals_rejected: int
    plan_results: list[tuple[int, str]]
    """(status, status_text) of the PlanResults (and goal results) received."""
    node_returncode: int | None
    node_log: str

    def failures(self, *, want: int, max_latency_s: float, replay_last: bool = True) -> list[str]:
        """Why the run does not meet the brief: latency, count, (i) for all, (ii) for all
        (only the last is required, but every one is reported), (iii) for the last."""
        out = []
        if not self.latency_s <= max_latency_s:
            out.append(f"first trajectory {self.latency_s:.2f} s after the first estimate sent once idle (at most {max_latency_s} s)")
        if self.trajectories < want:
            out.append(f"{self.trajectories} trajectories, wanted {want}")
        for k, c in enumerate(self.checks):
            last = k == len(self.checks) - 1
            fails = c.failures(replay=replay_last and last)
            out += [f"trajectory {k + 1}: {f}" for f in fails if last or f.startswith("(i)")]
        return out

    def summary(self) -> str:
        def at(t: float | None) -> str:
            return "-" if t is None else f"{t:.2f}"

        sent = "the accepted goal sent" if self.mode == "action" else "first estimate after it"
        lines = [
            f"{self.mode}{' (staged)' if self.staged else ''}: phase D = {self.phase_s:.2f} s; node idle seen at t = "
            f"{at(self.idle_seen_s)} s, {sent} at t = {at(self.first_estimate_after_idle_s)} s; "
            f"first trajectory {self.latency_s:.2f} s later; {self.trajectories} trajectories; "
            f"{self.estimates_sent} estimates, {self.goals_sent} goals ({self.goals_rejected} rejected) sent",
        ]
        lines += [f"  {k + 1}. {c.line()}" for k, c in enumerate(self.checks)]
        statuses: dict[str, int] = {}
        for status, text in self.plan_results:
            key = f"{status} ({text[:120]})" if status else "0 (solved)"
            statuses[key] = statuses.get(key, 0) + 1
        lines += [f"  plan result {k}: x{n}" for k, n in statuses.items()]
        return "\n".join(lines)


def run_session(
    mode: Mode,
    *,
    phase_s: float,
    output_dir: Path,
    node_exe: Path,
    domain_id: int,
    want: int,
    timeout_s: float,
    staged: bool = False,
    node_params: dict[str, str] | None = None,
    node_cwd: Path | None = None,
    replay_last: bool = True,
    echo: Callable[[str], None] | None = None,
    start_on_idle: bool | None = None,
) -> Session:
    """Start ``node_exe`` (its default parameters, ``output_dir`` and ``node_params``; with
    ``staged`` also ``start_delay_s`` = D - ``FIRST_ESTIMATE_AFTER_S`` and the client's clock
    starting when the node is idle: the old staging, a plan at the paper's instant) on
    ``domain_id``, run the client in ``mode`` from phase ``phase_s`` until ``want``
    trajectories (``timeout_s`` after the client starts), check them, stop the node.

    ``start_on_idle`` (default: staged, or a streaming mode): the truth's t = 0 is when the
    node first reports itself idle, so that the phase is the phase the planner meets (a node
    start-up of 10-25 s would otherwise move it on); the action mode sends its goal at once,
    while the node still configures, so its clock starts with the client."""
    import os
    import subprocess
    import tempfile

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    output_dir = Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    params = {"output_dir": str(output_dir), **(node_params or {})}
    if staged:
        params["start_delay_s"] = f"{max(phase_s - FIRST_ESTIMATE_AFTER_S, 0.0):.6f}"
    args = [str(node_exe), "--ros-args", *[a for k, v in params.items() for a in ("-p", f"{k}:={v}")]]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    log = tempfile.TemporaryFile(mode="w+")  # a file, not a pipe: a full pipe would stall the node
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, text=True, env=env, cwd=node_cwd)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    executor = SingleThreadedExecutor(context=ctx)
    gnc: StreamingGnc | None = None
    try:
        truth = paper_truth(phase_s)
        on_idle = (staged or mode != "action") if start_on_idle is None else start_on_idle
        gnc = StreamingGnc(truth, mode=mode, plan_file=output_dir / "plan.json", start_on_idle=on_idle, context=ctx)
        executor.add_node(gnc)
        if echo:
            echo(f"client: {mode}, phase D = {phase_s:.2f} s{' (staged)' if staged else ''}; waiting for the node ...")
        checks = spin_checking(
            lambda: executor.spin_once(timeout_sec=0.02),
            gnc,
            want=want,
            timeout_s=timeout_s,
            replay_last=replay_last,
            alive=lambda: proc.poll() is None,
        )
        results = [(int(r.status), str(r.status_text)) for r in gnc.plan_results]
        results += [(int(r.status), str(r.status_text)) for r in gnc.goal_results]
        session = Session(
            mode=mode,
            phase_s=phase_s,
            staged=staged,
            checks=checks,
            latency_s=gnc.latency_s(),
            idle_seen_s=gnc.idle_seen_s,
            first_estimate_after_idle_s=gnc.first_estimate_after_idle_s,
            trajectories=len(gnc.completed()),
            estimates_sent=gnc.estimates_sent,
            goals_sent=gnc.goals_sent,
            goals_rejected=gnc.goals_rejected,
            plan_results=results,
            node_returncode=None,
            node_log="",
        )
    finally:
        if gnc is not None:
            gnc.destroy_node()
        executor.shutdown()
        ctx.try_shutdown()
        if proc.poll() is None:
            proc.send_signal(2)  # SIGINT: the node stops its worker and exits
        try:
            rc: int | None = proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            rc = proc.wait(timeout=10)
        log.seek(0)
        text = log.read()
        log.close()
    session.node_returncode = rc
    session.node_log = text
    return session
