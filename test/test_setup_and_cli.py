"""The set-up is idempotent; the command-line entry points work from the venv."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ff_planner.paths import repo_root

VENV_BIN = Path(sys.prefix) / "bin"


def _clean_env() -> dict[str, str]:
    """The environment a new user has: no ROS or library variables set.

    ``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` is the guard of the wheels' start-up hook (it re-executes
    Python with ``<venv>/lib`` on LD_LIBRARY_PATH once); this process has it set.
    """
    unset = ("LD_LIBRARY_PATH", "AMENT_PREFIX_PATH", "PYTHONPATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE")
    env = {k: v for k, v in os.environ.items() if k not in unset}
    env["PATH"] = "/usr/bin:/bin"
    return env


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_second_setup_run_is_a_no_op() -> None:
    # `make -q` exits 0 only if every set-up target is up to date (nothing would run).
    proc = subprocess.run(
        ["make", "--no-print-directory", "-q", "setup-steps"], cwd=repo_root(), capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, f"set-up is not up to date after running it: {proc.stdout}{proc.stderr}"


@pytest.mark.parametrize("exe", ["ff-planner", "ff-planner-node", "python", "ff_planner_bridge"])
def test_venv_entry_points_exist(exe: str) -> None:
    assert (VENV_BIN / exe).is_file(), f"{VENV_BIN / exe} is missing"


def test_venv_python_imports_without_environment() -> None:
    code = "import rclpy, ff_planner, ff_planner_msgs.msg; print('ok')"
    proc = subprocess.run([str(VENV_BIN / "python"), "-c", code], env=_clean_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_preview_reports_the_paper_initial_state(tmp_path: Path) -> None:
    out = tmp_path / "preview.json"
    proc = subprocess.run(
        [str(VENV_BIN / "ff-planner"), "preview", "--output", str(out)], env=_clean_env(), capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert "PREVIEW" in proc.stdout and "nothing is planned" in proc.stdout
    record = json.loads(out.read_text())
    assert record["L_t"] == pytest.approx([0.0, 0.0, -50.552], abs=1e-3)
    assert record["L_b"] == pytest.approx([0.0, 0.0, 50.552], abs=1e-3)


def _run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(VENV_BIN / args[0]), *args[1:]], env=_clean_env(), capture_output=True, text=True, timeout=timeout)


def test_preview_of_a_scenario_gives_its_preload_reach_and_prechecks(tmp_path: Path) -> None:
    vega = repo_root() / "config" / "scenarios" / "paper_vega_rb.yaml"
    proc = _run("ff-planner", "preview", "--scenario", str(vega))
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "nothing is planned" in out and "prechecks     : pass" in out
    assert "[0.0, 0.0, -107.2042] N m s" in out  # L_t of the Vega stage, -5 deg/s
    assert "reach bound               : 3.791 m" in out
    # the same target 8 m further away: refused by the reach bound, exit 3, nothing planned
    import yaml

    data = yaml.safe_load(vega.read_text())
    data["target"]["com_position"][1] += 8.0
    far = tmp_path / "far.yaml"
    far.write_text(yaml.safe_dump(data))
    proc = _run("ff-planner", "preview", "--scenario", str(far))
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "surely infeasible" in proc.stdout and "no configuration reaches farther than 3.791 m" in proc.stdout


def test_help_gives_exit_codes_and_an_example() -> None:
    for args in (("ff-planner", "--help"), ("ff-planner", "plan", "--help"), ("ff-planner", "preview", "--help")):
        proc = _run(*args)
        assert proc.returncode == 0 and "exit codes: 0" in proc.stdout, args
    assert "example" in _run("ff-planner", "plan", "--help").stdout


def test_node_help_prints_usage_and_exits_without_starting_a_node() -> None:
    from ff_planner.online.params import SPECS

    proc = _run("ff-planner-node", "--help", timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: ff-planner-node")
    for spec in SPECS:  # every parameter, with its default
        assert f"  {spec.name} ({spec.kind}, default " in proc.stdout, spec.name
    assert "exit codes:" in proc.stdout and "target/odometry" in proc.stdout
    assert "configur" not in proc.stderr  # no node came up (it logs its configure)
    bad = _run("ff-planner-node", "--frobnicate", timeout=60)
    assert bad.returncode == 2 and "unknown argument '--frobnicate'" in bad.stderr


def test_bad_urdf_is_exit_2_naming_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j'/></robot>")
    proc = subprocess.run(
        [str(VENV_BIN / "ff-planner"), "model", "--urdf", str(bad)], env=_clean_env(), capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2
    assert str(bad) in proc.stderr


@pytest.mark.parametrize("path", ["package.xml", "msg_defs/ff_planner_msgs/package.xml"])
def test_package_manifests_are_valid_format_3(path: str) -> None:
    from catkin_pkg.package import parse_package

    pkg = parse_package(repo_root() / path)  # validates, raising on an invalid manifest
    assert pkg.package_format == 3
    build_type = pkg.get_build_type()
    assert build_type == ("ament_python" if path == "package.xml" else "ament_cmake")


@pytest.mark.parametrize(("given", "expected"), [(None, "1"), ("3", "3")])
def test_import_pins_math_threads_unless_the_user_set_them(given: str | None, expected: str) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    if given is not None:
        env["OMP_NUM_THREADS"] = given
    code = "import ff_planner, os; print(os.environ['OMP_NUM_THREADS'], os.environ['OPENBLAS_NUM_THREADS'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.split() == [expected, "1"]


@pytest.mark.parametrize("where", ["folder", "parent_is_a_file"])
def test_an_unwritable_output_is_refused_before_planning(tmp_path: Path, where: str) -> None:
    # an unwritable --output was a traceback after the whole plan; now exit 2 before it
    scenario = repo_root() / "config" / "scenarios" / "paper_sc_target.yaml"
    output = tmp_path
    if where == "parent_is_a_file":
        (tmp_path / "notes.txt").write_text("a file, not a folder")
        output = tmp_path / "notes.txt" / "plan.json"
    proc = _run("ff-planner", "plan", "--scenario", str(scenario), "--output", str(output))
    assert proc.returncode == 2, proc.stderr
    assert f"--output {output}" in proc.stderr and "step 1" not in proc.stderr  # nothing was solved
