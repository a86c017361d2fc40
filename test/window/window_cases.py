"""Shared cases and helpers of the capture-window tests (ff_planner.window, PlanningService.plan_window,
ff-planner plan --window-s): the paper's S/C case described D s earlier, and independent checks."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import yaml

from ff_planner.chaser_state import ChaserState, rewind
from ff_planner.momentum import preload_base_velocity
from ff_planner.paths import config_dir
from ff_planner.prechecks import reach_bound
from ff_planner.request import CaptureRequest
from ff_planner.target import TargetMotion, quat_to_matrix
from ff_planner.window import (
    CONTACT_STEP_S,
)

SCENARIO = config_dir() / "scenarios" / "paper_sc_target.yaml"


PAPER_TF_S = 7.199
"""The paper's optimum t_f: the scenario's target pose is at this time after its start."""


REVOLUTION_S = 72.0


FAR_OFFSET_M = np.array([0.0, 30.0, 0.0])
"""A target moved this far (world) is never within the chaser's reach (R_max 3.8 m)."""


def _chaser_before(chaser, paper_request, motion0, D: float) -> ChaserState:
    """The pre-loaded chaser of the paper's start, D s earlier (stamp -D)."""
    v_pre = preload_base_velocity(chaser, paper_request.q0, motion0.angular_momentum())
    return rewind(chaser, ChaserState(0.0, paper_request.q0, v_pre), D)


def _earlier(chaser, paper_request, motion0, D: float) -> CaptureRequest:
    """The request at the instant D s before the paper's start (state_time t0, assumed chaser)."""
    back = _chaser_before(chaser, paper_request, motion0, D)
    return dataclasses.replace(paper_request, target_state=motion0.retimed(-D).state, state_at_tf=False, q0=back.q, v0=None)


def _far(request: CaptureRequest) -> CaptureRequest:
    st = request.target_state
    return dataclasses.replace(request, target_state=dataclasses.replace(st, com_position=np.asarray(st.com_position) + FAR_OFFSET_M))


# -- independent checks ----------------------------------------------------------------------
def _same_rotation(q_a: np.ndarray, q_b: np.ndarray) -> float:
    """Largest entry of R(q_a) - R(q_b) (quaternions x y z w; the sign of q is not compared)."""
    return float(np.max(np.abs(quat_to_matrix(np.asarray(q_a)) - quat_to_matrix(np.asarray(q_b)))))


def _target_mismatch(motion: TargetMotion, reference: TargetMotion, t_ref: float) -> tuple[float, float]:
    """(rotation, position) differences between ``motion`` at its t = 0 and ``reference`` at t_ref."""
    want = reference.state_at(t_ref)
    rot = _same_rotation(motion.state.orientation, want.orientation)
    pos = float(np.max(np.abs(np.asarray(motion.state.com_position) - want.com_position)))
    return rot, pos


def _state_mismatch(a: ChaserState, b: ChaserState) -> float:
    return float(max(np.max(np.abs(a.q - b.q)), np.max(np.abs(a.v - b.v)), abs(a.stamp_s - b.stamp_s)))


GRID_STEP_S = 0.01


def _aim_problems(chaser, distance, aim_s: float) -> list[str]:
    """Why ``aim_s`` (s after the request's state time) is not the nearest contact in reach
    of its run of in-reach contact times (empty: it is, within one CONTACT_STEP_S)."""
    times, dist = distance
    r_max = reach_bound(chaser)
    k = int(np.argmin(np.abs(times - aim_s)))
    if abs(times[k] - aim_s) > GRID_STEP_S:
        return [f"the aim {aim_s:.2f} s is outside the checked times {times[0]:.2f}-{times[-1]:.2f} s"]
    problems = []
    if dist[k] > r_max:
        problems.append(f"the grasp point is {dist[k]:.3f} m from the centre of mass at the aim, beyond R_max {r_max:.3f} m")
        return problems
    lo, hi = k, k
    while lo > 0 and dist[lo - 1] <= r_max:
        lo -= 1
    while hi < len(dist) - 1 and dist[hi + 1] <= r_max:
        hi += 1
    if lo == 0 or hi == len(dist) - 1:
        problems.append("the run of in-reach contact times is not inside the checked times")
    nearest = lo + int(np.argmin(dist[lo : hi + 1]))
    if abs(times[nearest] - aim_s) > CONTACT_STEP_S + 1e-9:
        problems.append(f"the nearest contact of the run is at {times[nearest]:.2f} s ({dist[nearest]:.4f} m), not at the aim {aim_s:.2f} s")
    return problems


BOX_SCENARIO = {
    "name": "madeup_box",
    "description": "a made-up 600 kg box spinning +4 deg/s, its grasp point 1.3 m out",
    "chaser": {
        "urdf": str(config_dir() / "urdf" / "chaser_planar.urdf"),
        "root_joint": "planar",
        "grasp_frame": "grasp_tool",
        "base_position": [0.0, 0.0, 0.0],
        "base_orientation": [0.0, 0.0, 0.0, 1.0],
        "q_arm0_deg": [-50.0, 40.0, 40.0, -30.0],
    },
    "target": {
        "mass": 600.0,
        "inertia": [[400.0, 0, 0], [0, 400.0, 0], [0, 0, 400.0]],
        "shape": "box",
        "size": [1.6, 1.6, 1.6],
        "state_time": "t0",
        "com_position": [0.2, 4.9, 0.0],
        "orientation": [0, 0, 0.7071068, 0.7071068],
        "angular_velocity_deg_s": [0.0, 0.0, 4.0],
        "com_velocity": [0.0, 0.0, 0.0],
        "grasp_point_body": [0.0, -1.3, 0.0],
        "approach_axis_body": [0.0, 1.0, 0.0],
    },
    "problem": {
        "tf_min_s": 1.0,
        "tf_max_s": 60.0,
        "nodes": 30,
        "step1_nodes": 20,
        "kappa": [1.0, 0.02, 0.001],
        "collision_margin_m": 0.05,
        "momentum_condition": "eq6",
        "mayer_omega_unit": "deg/s",
    },
}
"""A capture whose starts 59.5-71 s pass every bound of the screen (reach of the centre of mass,
grasp speed and rate, the shoulder heuristic) while the arm cannot put its tool on the grasp
point from any of them: before the reach check, plan_window spent 4 attempts (8 step-1
starts of 150 iterations, 16 s of IPOPT) to answer infeasible."""


# -- 6. the command line ---------------------------------------------------------------------
def _t0_scenario(tmp_path: Path, chaser, paper_request, motion0, D: float, name: str, target_offset: np.ndarray | None = None) -> Path:
    """The paper's scenario file with state_time t0, at the instant D s before its start."""
    data = yaml.safe_load(SCENARIO.read_text())
    st = motion0.retimed(-D).state
    back = _chaser_before(chaser, paper_request, motion0, D)
    theta = math.atan2(back.q[3], back.q[2])
    data["name"] = name
    data["chaser"]["base_position"] = [float(back.q[0]), float(back.q[1]), 0.0]
    data["chaser"]["base_orientation"] = [0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)]
    data["chaser"]["q_arm0_deg"] = [float(a) for a in np.degrees(back.q[4:])]
    data["target"]["state_time"] = "t0"
    shift = np.zeros(3) if target_offset is None else target_offset
    data["target"]["com_position"] = [float(x) for x in np.asarray(st.com_position) + shift]
    data["target"]["orientation"] = [float(x) for x in st.orientation]
    data["target"]["angular_velocity_deg_s"] = [float(x) for x in np.degrees(st.angular_velocity)]
    data["target"]["com_velocity"] = [float(x) for x in st.com_velocity]
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path
