"""A GNC client that behaves like a real one (issue #22, item 5): ``ff-planner-node`` with its
DEFAULT parameters (only ``output_dir``), in its own process as a user runs it, and the
streaming client of ``ff_planner.sim.streaming_gnc`` sending its CURRENT estimates of the
paper's S/C target at a seeded random phase (no start_delay_s staging). What comes back is
checked against the truth: (i) every trajectory starts in the future on arrival, at most
80 s after it; (ii) the base's start is on the true chaser (2 mm, 0.05 deg) and the grasp frame
at contact on the true grasp point (2 mm); (iii) the node's plan file replays independently
onto the true grasp point (2 mm, 2 mm/s).

A node that plans for "now + latency" whatever the target's phase (the policy before the
capture windows of issue #22) fails here: its plans start where the grasp point is out of
reach, or come late. The same client against such a node staged by hand (``tools/demo_gnc.py
--staged``: start_delay_s set so that it plans at the paper's instant) passes the checks at
0.00 mm.

The seed is ``FF_PLANNER_GNC_SEED`` if set (to reproduce a run), else fixed per test.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from ff_planner.paths import repo_root
from ff_planner.sim.streaming_gnc import Session, random_phase, run_session

BUDGET_S = 120.0
"""The client's budget per run (from its start, the node's NLP build included), s."""
MAX_LATENCY_S = 10.0
"""The first trajectory at most this long after the first estimate sent once the node is idle, s."""
WANT = 3
NODE = Path(sys.prefix) / "bin" / "ff-planner-node"


def _domain(offset: int) -> int:
    """A domain of this module's own (225-232: see test/conftest.py), apart from the session's."""
    return 225 + (int(os.environ.get("ROS_DOMAIN_ID", "0")) + offset) % 8


def _seed(default: int) -> int:
    return int(os.environ.get("FF_PLANNER_GNC_SEED", default))


def _run(mode: str, tmp_path: Path, seed: int, want: int, offset: int) -> Session:
    session = run_session(
        mode,
        phase_s=random_phase(seed),
        output_dir=tmp_path / "out",
        node_exe=NODE,
        domain_id=_domain(offset),
        want=want,
        timeout_s=BUDGET_S,
        node_cwd=repo_root(),
    )
    print(session.summary())
    assert session.node_returncode == 0, session.node_log[-3000:]
    assert "Traceback" not in session.node_log, session.node_log[-3000:]
    return session


@pytest.mark.parametrize("mode", ["stream", "per_second"])
def test_streamed_estimates_get_checked_trajectories(mode: str, tmp_path: Path) -> None:
    """10 Hz (or one a second) current estimates, stamped now: the first trajectory within
    10 s of the first estimate sent once the node is idle, at least 3 of them, (i) for all,
    (ii) and (iii) for the last."""
    s = _run(mode, tmp_path, _seed(22 if mode == "stream" else 23), WANT, 0 if mode == "stream" else 2)
    fails = s.failures(want=WANT, max_latency_s=MAX_LATENCY_S)
    assert not fails, "\n".join(fails) + "\n" + s.summary()


def test_the_action_with_the_current_estimate_gets_a_checked_trajectory(tmp_path: Path) -> None:
    """wait_for_server, then a goal at once with the current estimate (the chaser from the
    measured topics): its result's trajectories meet (i) and (ii)."""
    s = _run("action", tmp_path, _seed(24), 1, 4)
    assert s.checks, s.summary()
    fails = s.checks[0].failures(replay=False)
    assert not fails, "\n".join(fails) + "\n" + s.summary()
