"""Checks before any solve: ill-posed planar requests are refused naming the field; surely
infeasible ones (out of reach, the arm inside the volume the target sweeps) are answered at
once with the reason, without building or solving an NLP."""

from __future__ import annotations

import dataclasses as dc
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from ff_planner.errors import RequestError
from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.prechecks import check_plane, infeasibility, reach_bound
from ff_planner.scenario import load_scenario, request_from_scenario

SCENARIOS = config_dir() / "scenarios"
EXE = Path(sys.prefix) / "bin" / "ff-planner"


@pytest.fixture(scope="module")
def sc():
    return load_scenario(SCENARIOS / "paper_sc_target.yaml")


@pytest.fixture(scope="module")
def chaser(sc):
    return load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)


def _plan(tmp_path: Path, edit) -> subprocess.CompletedProcess:
    data = yaml.safe_load((SCENARIOS / "paper_sc_target.yaml").read_text())
    edit(data)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    cmd = [str(EXE), "plan", "--scenario", str(path), "--output", str(tmp_path / "p.json"), "--quiet"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("name", ["paper_sc_target.yaml", "paper_vega_rb.yaml", "sc_target_3d.yaml"])
def test_the_bundled_scenarios_pass(name: str) -> None:
    s = load_scenario(SCENARIOS / name)
    chaser = load_chaser(s.chaser.urdf, s.chaser.root_joint, s.chaser.grasp_frame)
    request = request_from_scenario(s, chaser)
    check_plane(chaser, request)
    assert infeasibility(chaser, request) == []


def test_reach_bound_holds_in_every_configuration(chaser) -> None:
    bound = reach_bound(chaser)
    rng = np.random.default_rng(3)
    m, d = chaser.model, chaser.model.createData()
    fid = chaser.grasp_frame_id()
    worst = 0.0
    for _ in range(500):
        q, _ = chaser.random_state(rng)
        pin.framesForwardKinematics(m, d, q)
        pin.centerOfMass(m, d, q)
        worst = max(worst, float(np.linalg.norm(d.oMf[fid].translation - d.com[0])))
    assert worst <= bound <= 1.5 * worst  # a bound, and not a useless one


def test_a_grasp_point_out_of_reach_is_infeasible_at_once(tmp_path: Path) -> None:
    proc = _plan(tmp_path, lambda d: d["target"].update(com_position=[0.3, 12.0, 0.0]))
    assert proc.returncode == 3, proc.stderr
    plan = json.loads((tmp_path / "p.json").read_text())
    assert plan["status"] == "infeasible" and plan["solve"]["step1_status"] == "not run"
    assert any(r.startswith("reach:") for r in plan["diagnosis"]), plan["diagnosis"]


def test_an_arm_inside_the_swept_volume_is_infeasible_at_once(tmp_path: Path) -> None:
    # the 2 m box spinning 1.1 m closer: its corners sweep through the arm at rest
    proc = _plan(tmp_path, lambda d: d["target"].update(com_position=[0.3149, 4.3, 0.0]))
    assert proc.returncode == 3, proc.stderr
    plan = json.loads((tmp_path / "p.json").read_text())
    assert plan["status"] == "infeasible" and plan["solve"]["iterations"] == 0
    (reason,) = plan["diagnosis"]
    # the arm at rest is inside the box whatever its turn: in collision at every start
    assert reason.startswith("swept volume:") and "in collision with the target for every admissible t_f" in reason
    assert "swept volume" in proc.stdout


@pytest.mark.slow
def test_an_arm_the_target_sweeps_through_later_is_left_to_the_nlp(chaser, sc) -> None:
    """0.5 m closer, the box's corners sweep through the arm at rest (2.7 cm deep) long after
    some starts: the arm can move away first, so this is no proof of infeasibility (it was
    refused as one before; measured: it plans, t_f 4.59 s, 0.26 m clear)."""
    request = request_from_scenario(sc, chaser)
    closer = dc.replace(request, target_state=dc.replace(request.target_state, com_position=np.array([0.3149, 4.7, 0.0])))
    assert request.state_at_tf and infeasibility(chaser, closer) == []
    from ff_planner.service import PlannerSettings, PlanningService

    plan = PlanningService(chaser, PlannerSettings()).plan(closer)
    assert plan.status == "solved", plan.status_text
    assert plan.verification.min_clearance_m > 0.05


def test_a_colliding_start_is_named(chaser, sc) -> None:
    request = request_from_scenario(sc, chaser)
    # the target's centre at t_0 right next to the base: in collision at once
    near = dc.replace(request, state_at_tf=False, target_state=dc.replace(request.target_state, com_position=np.array([0.0, 2.2, 0.0])))
    (finding,) = infeasibility(chaser, near)
    assert finding.check == "swept volume" and "at t_0 is in collision" in finding.reason


@pytest.mark.parametrize(
    ("field", "edit"),
    [
        ("target.angular_velocity_deg_s", lambda d: d["target"].update(angular_velocity_deg_s=[1.0, 0.0, -5.0])),
        ("target.com_velocity", lambda d: d["target"].update(com_velocity=[0.0, 0.0, 0.05])),
        ("target.grasp_point_body", lambda d: d["target"].update(grasp_point_body=[0.0, -1.6, 0.2])),
    ],
)
def test_an_out_of_plane_target_is_refused_naming_the_field(tmp_path: Path, field: str, edit) -> None:
    proc = _plan(tmp_path, edit)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert field in proc.stderr and "planar" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_out_of_plane_requests_are_refused_by_the_core(chaser, sc) -> None:
    request = request_from_scenario(sc, chaser)
    tilted = dc.replace(request, target_state=dc.replace(request.target_state, angular_velocity=np.radians([0.0, 2.0, -5.0])))
    with pytest.raises(RequestError, match="target.angular_velocity"):
        check_plane(chaser, tilted)
    axis = dc.replace(request, target_body=dc.replace(request.target_body, approach_axis_body=np.array([0.0, 0.8, 0.6])))
    with pytest.raises(RequestError, match="target.approach_axis_body"):
        check_plane(chaser, axis)


def test_gnc_noise_out_of_the_plane_is_projected_and_said(chaser, sc) -> None:
    from ff_planner.prechecks import plane_projection

    request = request_from_scenario(sc, chaser)
    assert plane_projection(chaser, request) == []  # the paper's case lies in the plane
    w = np.radians(-5.0) * np.array([np.sin(np.radians(0.5)), 0.0, np.cos(np.radians(0.5))])  # 0.5 deg tilt
    noisy = dc.replace(request, target_state=dc.replace(request.target_state, angular_velocity=w))
    check_plane(chaser, noisy)  # within the tolerance: not refused
    (note,) = [n for n in plane_projection(chaser, noisy) if n.startswith("target.angular_velocity")]
    assert "0.5 deg" in note and "projected" in note


@pytest.mark.parametrize("urdf_root", [("chaser_planar.urdf", "planar"), ("chaser_3d.urdf", "free_flyer")])
def test_tool_speed_bounds_hold_in_every_sampled_state(urdf_root) -> None:
    """The grasp frame's speed and angular rate, with the base velocity from the conserved
    momentum (P = 0, |L| = 50 N m s in a random direction of the root's rows) and arm rates
    at random within their limits, never exceed the bounds; and the bounds are not useless
    (within 10x of the worst sampled state)."""
    from ff_planner.prechecks import tool_speed_bounds

    urdf, root = urdf_root
    chaser = load_chaser(config_dir() / "urdf" / urdf, root, "grasp_tool")
    m, d = chaser.model, chaser.model.createData()
    fid, nb = chaser.grasp_frame_id(), chaser.nv_base
    rows = chaser.momentum_rows
    L = 50.0
    v_max, w_max = tool_speed_bounds(chaser, chaser.v_arm_limit, L)
    rng = np.random.default_rng(11)
    worst_v = worst_w = 0.0
    for _ in range(400):
        q = chaser.configuration(rng.uniform(chaser.q_arm_lower, chaser.q_arm_upper))
        dphi = chaser.v_arm_limit * rng.choice([-1.0, 1.0], size=chaser.n_arm) * rng.uniform(0.8, 1.0, size=chaser.n_arm)
        h = np.zeros(6)
        direction = rng.normal(size=3)
        h[3:] = L * (direction if root == "free_flyer" else np.array([0.0, 0.0, np.sign(direction[2])])) / (
            np.linalg.norm(direction) if root == "free_flyer" else 1.0
        )
        pin.computeCentroidalMap(m, d, q)
        pin.centerOfMass(m, d, q)
        T = np.eye(6)
        T[3:, :3] = pin.skew(d.com[0])
        A = (T @ d.Ag)[rows]
        v_b = np.linalg.solve(A[:, :nb], h[rows] - A[:, nb:] @ dphi)
        v = np.concatenate([v_b, dphi])
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        tw = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        worst_v = max(worst_v, float(np.linalg.norm(tw.linear)))
        worst_w = max(worst_w, float(np.linalg.norm(tw.angular)))
    assert worst_v <= v_max and worst_w <= w_max
    assert v_max <= 10 * worst_v and w_max <= 10 * worst_w


def test_a_grasp_feature_too_fast_for_the_rate_limits_is_infeasible_at_once(chaser, sc) -> None:
    """A light target (10 kg m^2, so the pre-load barely turns the base) spinning at 40 deg/s
    with joint rates capped at 2 deg/s: the grasp frame can neither turn with the nozzle nor
    keep up with it, and both named checks say so with the numbers. With the URDF's
    15 deg/s rate limits, the same target passes both checks (they are bounds, not guesses)."""
    request = request_from_scenario(sc, chaser)
    assert infeasibility(chaser, request) == []
    body = dc.replace(request.target_body, inertia=np.eye(3) * 10.0)
    state = dc.replace(request.target_state, angular_velocity=np.radians([0.0, 0.0, -40.0]))
    fast = dc.replace(request, target_body=body, target_state=state)
    assert not {f.check for f in infeasibility(chaser, fast)} & {"grasp rate", "grasp speed"}
    slow = dc.replace(fast, v_arm_limit=np.full(chaser.n_arm, np.radians(2.0)))
    found = {f.check: f.reason for f in infeasibility(chaser, slow)}
    assert "spins at 40.0 deg/s" in found.get("grasp rate", ""), found
    assert "moves at 1.117 m/s" in found.get("grasp speed", ""), found
