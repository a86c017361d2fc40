"""Issue #12's 3D scenarios (a Vega-like rocket body nutating, a target spinning about an axis
out of the arm's plane met in SE(3)): the files, the grasp frame of a full (SE(3)) grasp and
its refusals, and the nutating body's closed form. Both are planned and verified in
test/ocp/test_capture_ocp.py (the 3D test, on the NLPs it builds once)."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.errors import ScenarioError
from ff_planner.ocp.target_model import MotionParameters
from ff_planner.paths import config_dir
from ff_planner.scenario import load_scenario

SCENARIOS = config_dir() / "scenarios"
POS_TOL = 0.002  # m, issue #12
VEL_TOL = 0.002  # m/s


def test_a_full_grasp_needs_a_perpendicular_x_axis(tmp_path) -> None:
    import yaml

    data = yaml.safe_load((SCENARIOS / "sc_tilted_spin_3d.yaml").read_text())
    data["target"]["grasp_x_axis_body"] = [0.0, 1.0, 0.2]
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match="grasp_x_axis_body.*perpendicular"):
        load_scenario(bad)
    del data["target"]["grasp_x_axis_body"]
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match="needs grasp_x_axis_body"):
        load_scenario(bad)


def test_rotation_helpers_are_consistent() -> None:
    # the grasp frame of the tilted scenario is a rotation with y = the approach axis
    body = load_scenario(SCENARIOS / "sc_tilted_spin_3d.yaml").target.body
    R = body.grasp_rotation_body()
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 1], body.approach_axis_body)
    assert pin.log3(R).shape == (3,)


def test_the_vega_body_nutates_and_its_motion_has_the_closed_form() -> None:
    sc = load_scenario(SCENARIOS / "vega_nutating_3d.yaml")
    from ff_planner.target import TargetMotion

    motion = TargetMotion(sc.target.body, sc.target.state)
    assert not motion.is_steady_rotation
    params = MotionParameters.of(motion, (-sc.problem.tf_max_s, 0.0))
    assert params.form == "axisymmetric"
    # the symmetry axis (body y) cones about h: it leaves the x-y plane before contact, and
    # the nozzle moves along z at contact
    tilts = [abs(motion.rotation_and_rate(t)[0][2, 1]) for t in np.linspace(-10.0, 0.0, 21)]
    assert max(tilts) > 0.02
    assert abs(motion.grasp(0.0)[1][2]) > 0.03


def test_the_request_door_refuses_a_broken_grasp_frame() -> None:
    from ff_planner.target import TargetBody

    body = load_scenario(SCENARIOS / "sc_tilted_spin_3d.yaml").target.body
    broken: TargetBody = dc.replace(body, grasp_x_axis_body=None)
    assert "needs grasp_x_axis_body" in (broken.grasp_frame_problem() or "")
    assert dc.replace(body, grasp_match="axis", grasp_x_axis_body=None).grasp_frame_problem() is None
    assert "perpendicular" in (dc.replace(body, grasp_x_axis_body=np.array([0.0, 1.0, 0.0])).grasp_frame_problem() or "")
