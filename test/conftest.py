"""Shared fixtures: the bundled chasers under both root joints, an isolated ROS domain."""

from __future__ import annotations

import hashlib
import os
import random

import pytest

from ff_planner.paths import config_dir

# Several ROS 2 contexts may run in one test session; keep them off other runs' traffic.
# The session's default domain is in [100, 200]; tests that need a domain of their own take
# one outside it, offset by the default's last digit: 10s the in-process planning harnesses
# (one per module), 20s the closed loop, 30s readiness, 40s bag regression, 50s
# bags, 60s colcon, 70s action, 80s garbage stream, 90s killed recorder, 201+ GNC client,
# 220s shutdown, 225-232 streaming GNC.
# With pytest-xdist (`make test` runs two workers, tools/run_tests.sh) the workers share one
# base, a multiple of ten drawn from the run's id, and add their index: their defaults differ
# in the last digit, so the families above never meet across workers (a file runs whole on
# one worker: --dist loadfile).
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
if _worker.startswith("gw") and _worker[2:].isdigit():
    _run = os.environ.get("PYTEST_XDIST_TESTRUNUID", "")
    _run_base = 100 + 10 * (int(hashlib.sha256(_run.encode()).hexdigest(), 16) % 10)
    os.environ["ROS_DOMAIN_ID"] = str(_run_base + int(_worker[2:]) % 10)
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(100, 200)))
os.environ.setdefault("OMP_NUM_THREADS", "1")

PLANAR_URDF = config_dir() / "urdf" / "chaser_planar.urdf"
URDF_3D = config_dir() / "urdf" / "chaser_3d.urdf"
CHASER_CASES = [
    pytest.param((PLANAR_URDF, "planar"), id="planar_chaser-planar"),
    pytest.param((PLANAR_URDF, "free_flyer"), id="planar_chaser-free_flyer"),
    pytest.param((URDF_3D, "free_flyer"), id="3d_chaser-free_flyer"),
    pytest.param((URDF_3D, "planar"), id="3d_chaser-planar"),
]


@pytest.fixture(scope="session", params=CHASER_CASES)
def chaser(request: pytest.FixtureRequest):
    """Each bundled chaser URDF under each root joint."""
    from ff_planner.model import load_chaser

    urdf, root = request.param
    return load_chaser(urdf, root, "grasp_tool")


@pytest.fixture(scope="session")
def planar_chaser():
    """The paper's planar chaser with a planar root joint."""
    from ff_planner.model import load_chaser

    return load_chaser(PLANAR_URDF, "planar", "grasp_tool")
