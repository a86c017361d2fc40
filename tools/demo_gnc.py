"""The demo: a GNC client that behaves like a real one talks to ff-planner-node over ROS 2.

Starts ``ff-planner-node`` in its own process with its DEFAULT parameters (the paper's
generic spacecraft scenario; only ``output_dir``), and runs the streaming GNC client of
``ff_planner.sim.streaming_gnc`` against it: a noise-free truth of the paper's S/C target
(-5 deg/s flat spin) at an arbitrary phase (the paper's start geometry moved back by a random
D in [0, 72) s; ``--seed`` makes it reproducible), its current estimate streamed on
``target/odometry`` at 10 Hz, stamped now, and the coasting chaser's measured state on
``joint_states`` and ``chaser/odometry`` at 50 Hz. No start_delay_s staging: when the plan
starts is the node's business. The demo waits for the node's trajectories, checks them
against the truth (start in the future on arrival, base start and grasp at contact on the
true chaser and grasp point, the plan file replayed independently) and prints a summary. The
node writes out/plan.json and out/plan.png.

usage: .venv/bin/python tools/demo_gnc.py [--timeout S] [--output-dir DIR] [--node EXE]
       [--mode stream|per_second|action] [--seed N | --phase D] [--want N] [--staged]
``--node`` runs another ff_planner node executable (test/ros/test_colcon.py: the one a
``colcon build`` installed, ``install/ff_planner/lib/ff_planner/ff_planner_node``).
``--staged`` is the old staging, to compare with a node that plans for "now + latency": the
node gets start_delay_s = D - 0.1 s and the client's clock starts when the node is idle, so
the first plan starts at the paper's instant.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
from pathlib import Path

from ff_planner.sim.gnc_session import run_session
from ff_planner.sim.gnc_truth import random_phase

REPO = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--timeout", type=float, default=180.0, help="how long the client waits for the trajectories, s")
    ap.add_argument("--output-dir", default="out", help="where the node writes plan.json and plan.png")
    ap.add_argument("--node", help="the node executable (default: ff-planner-node next to this Python)")
    ap.add_argument("--mode", choices=("stream", "per_second", "action"), default="stream", help="10 Hz estimates, one a second, or the action")
    ap.add_argument("--seed", type=int, help="the phase's seed (default: drawn, and printed)")
    ap.add_argument("--phase", type=float, help="the phase D itself, s (instead of a seed's)")
    ap.add_argument("--want", type=int, default=1, help="stop after this many trajectories")
    ap.add_argument("--staged", action="store_true", help="the old start_delay_s staging (see the module text)")
    args = ap.parse_args()
    domain = int(os.environ.get("ROS_DOMAIN_ID") or random.SystemRandom().randint(100, 200))
    node_exe = Path(args.node) if args.node else Path(sys.prefix) / "bin" / "ff-planner-node"
    out = Path(args.output_dir)
    if not out.is_absolute():  # as the node takes it: the source tree's out/, or the working directory's
        out = (Path.cwd() if args.node else REPO) / out
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(1_000_000)
    phase = args.phase if args.phase is not None else random_phase(seed)
    print(f"demo: phase D = {phase:.2f} s" + ("" if args.phase is not None else f" (--seed {seed})"), flush=True)
    print(f"demo: starting {node_exe.name} with its default parameters (ROS_DOMAIN_ID={domain}) ...", flush=True)
    session = run_session(
        args.mode,
        phase_s=phase,
        output_dir=out,
        node_exe=node_exe,
        domain_id=domain,
        want=args.want,
        timeout_s=args.timeout,
        staged=args.staged,
        node_cwd=None if args.node else REPO,
        echo=lambda s: print(f"demo: {s}", flush=True),
    )
    print(f"demo: {session.summary()}", flush=True)
    if os.environ.get("FF_PLANNER_DEMO_NODE_LOG"):
        Path(os.environ["FF_PLANNER_DEMO_NODE_LOG"]).write_text(session.node_log)
    if session.node_returncode not in (0, None):
        print(f"demo: the node exited with code {session.node_returncode}:\n{session.node_log[-3000:]}", file=sys.stderr)
    if not session.checks:
        print("demo: no trajectory within the timeout", file=sys.stderr)
        print(session.node_log[-3000:], file=sys.stderr)
        return 1
    first = session.checks[0]
    solved = [r for r in session.plan_results if r[0] == 0]
    if solved:
        print(f"demo: plan result: status 0 ({solved[0][1]})")
    print(f"demo: first trajectory {session.latency_s:.2f} s after the first estimate sent once the node was idle; "
          f"start {first.lead_s:.2f} s after its arrival, t_f {first.tf_s:.2f} s, joint trajectory: {first.points} points")
    fails = session.failures(want=args.want, max_latency_s=float("inf"))
    for f in fails:
        print(f"demo: FAILED {f}", file=sys.stderr)
    print(f"demo: the node wrote {out}/plan.json and {out}/plan.png")
    return 0 if not fails else 3


if __name__ == "__main__":
    raise SystemExit(main())
