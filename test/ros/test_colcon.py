"""``colcon build`` of ff_planner and ff_planner_msgs in a temporary workspace (colcon from
PyPI, the ROS 2 wheels standing in for a sourced Jazzy), then the installed node, started as
``ros2 run ff_planner ff_planner_node`` would start it, plans the demo estimate."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from ff_planner.paths import source_tree

REPO = source_tree()
VENV = Path(sys.prefix)


def _env() -> dict[str, str]:
    # the venv stands in for /opt/ros/jazzy; no trace of the source tree on the paths
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "COLCON_PREFIX_PATH")}
    env.update(PATH=f"{VENV / 'bin'}:{env.get('PATH', '')}", AMENT_PREFIX_PATH=str(VENV), CMAKE_PREFIX_PATH=str(VENV))
    return env


@pytest.mark.slow
def test_colcon_builds_and_the_installed_node_plans_the_demo_estimate(tmp_path: Path) -> None:
    assert REPO is not None, "run from the source tree"
    ws = tmp_path / "ws"
    ws.mkdir()
    build = subprocess.run(
        [
            str(VENV / "bin" / "colcon"),
            "--log-base", str(ws / "log"),
            "build",
            "--base-paths", str(REPO), str(REPO / "msg_defs"),
            "--build-base", str(ws / "build"),
            "--install-base", str(ws / "install"),
            "--cmake-args", f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python'}", "-DBUILD_TESTING=OFF",
        ],
        cwd=ws, env=_env(), capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert build.returncode == 0, build.stdout + build.stderr
    assert "2 packages finished" in build.stdout, build.stdout
    install = ws / "install"
    exe = install / "ff_planner" / "lib" / "ff_planner" / "ff_planner_node"
    assert exe.is_file() and os.access(exe, os.X_OK)  # where `ros2 run ff_planner ff_planner_node` looks
    share = install / "ff_planner" / "share" / "ff_planner"
    for data in (
        "package.xml",
        "config/ff_planner.yaml",
        "config/urdf/chaser_planar.urdf",
        "config/urdf/chaser_3d.srdf",
        "config/scenarios/paper_sc_target.yaml",
        "test/data/gnc_sc_estimates/metadata.yaml",
        "test/data/gnc_sc_estimates.expected.yaml",
    ):
        assert (share / data).is_file(), data
    assert (install / "ff_planner" / "share" / "ament_index" / "resource_index" / "packages" / "ff_planner").is_file()

    # the installed package finds its files through the ament index, not the repository
    source = f"source {shlex.quote(str(install / 'setup.bash'))}"
    probe = (
        "import ff_planner, ff_planner_msgs.action; from ff_planner.paths import config_dir, msg_dir, source_tree; "
        "print(ff_planner.__file__); print(config_dir()); print(msg_dir()); print(source_tree())"
    )
    out = subprocess.run(
        ["bash", "-c", f"{source} && exec python -c {shlex.quote(probe)}"],
        cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    module, config, msgs, tree = out.stdout.split()
    assert module.startswith(str(install)), module
    assert config == str(share / "config") and msgs.startswith(str(install / "ff_planner_msgs" / "share"))
    assert tree == "None"

    # the demo's GNC client against the installed node
    demo = [sys.executable, str(REPO / "tools" / "demo_gnc.py"), "--node", str(exe), "--output-dir", str(tmp_path / "out")]
    env = dict(_env(), ROS_DOMAIN_ID=str(60 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 10))
    run = subprocess.run(
        ["bash", "-c", f"{source} && exec {shlex.join(demo)}"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=400
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "plan result: status 0" in run.stdout, run.stdout
    assert (tmp_path / "out" / "plan.json").is_file()
    plan_urdf = (tmp_path / "out" / "plan.json").read_text()
    assert str(share / "config" / "urdf" / "chaser_planar.urdf") in plan_urdf or "config/urdf/chaser_planar.urdf" in plan_urdf
