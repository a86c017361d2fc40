"""ff-planner-node as its own process: it stops cleanly on signals, and a GNC client in another
process (the demo) gets a trajectory and its plan file."""

from __future__ import annotations

import re
import time

import pytest


@pytest.mark.parametrize(("sig", "sim_time"), [("SIGINT", False), ("SIGTERM", False), ("SIGTERM", True)])
@pytest.mark.slow
def test_node_process_shuts_down_cleanly(sig: str, sim_time: bool) -> None:
    """SIGINT and SIGTERM stop the node, also on sim time with no /clock publisher (no timer
    is ever due: a Python SIGTERM handler never ran there, and the node ran on)."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.prefix) / "bin" / "ff-planner-node"
    env = dict(os.environ, ROS_DOMAIN_ID=str(220 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10))
    args = [str(exe), "--ros-args", "-p", "use_sim_time:=true"] if sim_time else [str(exe)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    time.sleep(3.0)  # up and building its NLPs
    assert proc.poll() is None, proc.stdout.read()
    proc.send_signal(getattr(signal, sig))
    try:
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    out = proc.stdout.read()
    assert rc == 0, out
    assert "Traceback" not in out, out


@pytest.mark.slow
def test_gnc_client_in_another_process_gets_a_trajectory(tmp_path) -> None:
    import os
    import subprocess
    import sys
    from pathlib import Path

    from ff_planner.paths import repo_root

    # another domain: this module's in-process node must not answer the demo's estimate
    domain = str(201 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 15)
    proc = subprocess.run(
        [sys.executable, str(repo_root() / "tools" / "demo_gnc.py"), "--output-dir", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, ROS_DOMAIN_ID=domain),
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "plan result: status 0" in proc.stdout, proc.stdout
    # one point every trajectory_point_period_s (0.05 s) from 0 to t_f
    tf = float(re.search(r"t_f ([0-9.]+) s", proc.stdout).group(1))
    points = int(re.search(r"joint trajectory: (\d+) points", proc.stdout).group(1))
    assert abs(points - (tf / 0.05 + 1)) <= 1.5, (points, tf)
    assert (Path(tmp_path) / "plan.json").is_file() and (Path(tmp_path) / "plan.png").is_file()
