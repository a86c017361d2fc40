"""The package's layers, enforced (issue #24, item 6): each layer imports only the layers
below it, and nothing below ``ros`` imports ROS.

- **core** (``ff_planner/*.py`` but the apps, ``model/``, ``ocp/``, ``transcription/``): the
  dynamics, the problem, the solver pipeline, verification, plans and plots;
- **online** (``ff_planner/online``): the live planning policy, ROS-free;
- **ros** (``ff_planner/ros``): the node, its doors and messages;
- **apps** (``ff_planner/sim``, ``cli.py`` and ``cli_*.py``, ``bench.py``): simulators, clients, commands.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ff_planner"
ORDER = {"core": 0, "online": 1, "ros": 2, "apps": 3}
ROS_ROOTS = ("rclpy", "rcl_interfaces", "rosidl_runtime_py", "builtin_interfaces")


def _layer(module: str) -> str:
    parts = module.split(".")
    sub = parts[1] if len(parts) > 1 else ""
    if sub in ("online", "ros"):
        return sub
    if sub in ("sim", "cli", "bench") or sub.startswith("cli_"):
        return "apps"
    return "core"


def _is_ros(name: str) -> bool:
    root = name.split(".")[0]
    return root in ROS_ROOTS or root.endswith("_msgs")


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every absolute import in ``path``, at any depth (local imports too)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
    return found


def _module(path: Path, package: Path) -> str:
    rel = path.relative_to(package.parent).with_suffix("")
    return ".".join(p for p in rel.parts if p != "__init__")


def layer_violations(package: Path = PACKAGE) -> list[str]:
    """Every import that goes up a layer, or into ROS below ``ros``: 'file:line: a -> b'."""
    out = []
    for path in sorted(package.rglob("*.py")):
        module = _module(path, package)
        mine = _layer(module)
        for line, name in _imports(path):
            if name.startswith("ff_planner.") or name == "ff_planner":
                theirs = _layer(name)
                if ORDER[theirs] > ORDER[mine]:
                    out.append(f"{path.relative_to(package.parent)}:{line}: {mine} {module} imports {theirs} {name}")
            elif _is_ros(name) and ORDER[mine] < ORDER["ros"]:
                out.append(f"{path.relative_to(package.parent)}:{line}: {mine} {module} imports ROS ({name})")
    return out


def test_no_layer_imports_one_above_it() -> None:
    assert layer_violations() == []


def test_the_check_finds_an_import_up_a_layer(tmp_path: Path) -> None:
    fake = tmp_path / "ff_planner"
    (fake / "online").mkdir(parents=True)
    (fake / "ros").mkdir()
    (fake / "__init__.py").write_text("")
    (fake / "target.py").write_text("from ff_planner.online.live import LivePlanner\n")
    (fake / "online" / "live.py").write_text("def f():\n    import rclpy\n")
    (fake / "ros" / "node.py").write_text("from ff_planner.sim.ros_node import main\nimport rclpy\n")
    found = layer_violations(fake)
    said = "\n".join(found)
    assert len(found) == 3, said
    assert "ff_planner/target.py:1: core ff_planner.target imports online" in said
    assert "ff_planner/online/live.py:2: online ff_planner.online.live imports ROS (rclpy)" in said
    assert "ff_planner/ros/node.py:1: ros ff_planner.ros.node imports apps" in said


@pytest.mark.parametrize("module", ["ff_planner.online.live", "ff_planner.online.jobs", "ff_planner.service", "ff_planner.cli"])
def test_the_online_layer_and_the_core_load_no_ros(module: str) -> None:
    """At run time too: importing them loads neither rclpy nor a message package."""
    code = (
        f"import sys, {module}\n"
        "ros = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces') or m.split('.')[0].endswith('_msgs'))\n"
        "print(ros)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == "[]", out.stdout


MAX_LINES = 500
"""No Python file of the project is longer (issue #24: small modules with names that say what they hold)."""


def long_files(root: Path, max_lines: int = MAX_LINES) -> list[str]:
    """'path: n lines' of every .py file under ``root``'s ff_planner, test and tools folders longer than ``max_lines``."""
    out = []
    for folder in ("ff_planner", "test", "tools"):
        for path in sorted((root / folder).rglob("*.py")):
            n = len(path.read_text().splitlines())
            if n > max_lines:
                out.append(f"{path.relative_to(root)}: {n} lines")
    return out


def test_no_file_is_over_500_lines() -> None:
    assert long_files(PACKAGE.parent) == []


def test_the_length_check_finds_a_long_file(tmp_path: Path) -> None:
    (tmp_path / "ff_planner").mkdir()
    (tmp_path / "test").mkdir()
    (tmp_path / "ff_planner" / "short.py").write_text("x = 1\n" * MAX_LINES)
    (tmp_path / "test" / "long.py").write_text("x = 1\n" * (MAX_LINES + 1))
    assert long_files(tmp_path) == [f"test/long.py: {MAX_LINES + 1} lines"]


def test_the_node_is_a_shell() -> None:
    """``ros/node.py`` holds callbacks -> online -> publish, no policy: at most 450 lines, and
    it decides no start, window or join itself (those names live in ``online.live``)."""
    text = (PACKAGE / "ros" / "node.py").read_text()
    assert len(text.splitlines()) <= 450
    for policy in ("plan_window(", "join_request(", "capture_request(", "live_horizon_s("):
        assert policy not in text, policy
