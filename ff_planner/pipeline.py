"""From a request to a verified Plan: planner -> samples -> verification -> Plan.

This is the one entry point the CLI and the ROS node call (``plan_request``); scenarios are
turned into requests by ``plan_input_from_scenario``.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pinocchio as pin

from ff_planner.fuel import delta_v
from ff_planner.ocp.nlp import STOPPED
from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_split
from ff_planner.paths import repo_root
from ff_planner.plan import Plan
from ff_planner.planner import PlanInput, PlanOutcome, Planner
from ff_planner.scenario import Scenario, ScenarioError
from ff_planner.target import matrix_to_quat
from ff_planner.transcription import get_transcription
from ff_planner.verify import VerifyTolerances, verify_plan

__all__ = ["plan_input_from_scenario", "plan_request", "build_plan", "MIN_SAMPLES"]

MIN_SAMPLES = 201
_INFEASIBLE = {"Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility"}


def plan_input_from_scenario(scenario: Scenario, chaser: Chaser) -> PlanInput:
    """The planning request a scenario describes."""
    c, t, p = scenario.chaser, scenario.target, scenario.problem
    if len(c.q_arm0) != chaser.n_arm:
        raise ScenarioError(
            scenario.source, "chaser.q_arm0_deg", f"has {len(c.q_arm0)} angles, the arm has {chaser.n_arm} joints"
        )
    return PlanInput(
        target_body=t.body,
        target_state=t.state,
        state_at_tf=t.state_time == "t_f",
        q0=chaser.configuration(c.q_arm0, c.base_position, c.base_orientation),
        tf_min_s=p.tf_min_s,
        tf_max_s=p.tf_max_s,
        kappa=p.kappa,
        kinetic_energy_max_j=p.kinetic_energy_max_j,
        collision_margin_m=p.collision_margin_m,
        eq6=p.momentum_condition == "eq6",
        mayer_omega_unit=p.mayer_omega_unit,
    )


def _status(outcome: PlanOutcome) -> tuple[str, str]:
    for step in (outcome.step1, outcome.step2):
        if step is None:
            continue
        sol = step.solution
        if not sol.success:
            if sol.status == STOPPED:
                return "timeout", f"solver time limit reached in the {step.method} ({step.objective_name}) step"
            word = "infeasible" if sol.status in _INFEASIBLE else "not_converged"
            return word, f"{step.method} ({step.objective_name}) step: IPOPT {sol.status} after {sol.iterations} iterations"
    return "solved", "both steps converged"


def build_plan(
    planner: Planner, outcome: PlanOutcome, scenario_name: str, tol: VerifyTolerances | None = None
) -> Plan:
    """Sample the solution, verify it and assemble the Plan."""
    chaser, problem = planner.chaser, planner.problem
    layout = problem.layout
    final = outcome.final
    sol = final.solution
    tr = get_transcription(final.method, final.nodes)
    tf = sol.tf
    t = np.linspace(0.0, tf, MIN_SAMPLES)
    W = tr.interpolation_matrix(t / tf)
    Xs, Us = sol.X @ W.T, sol.U @ W.T
    p = outcome.p_target
    m, d = chaser.model, chaser.model.createData()
    fid = chaser.grasp_frame_id()
    nb = chaser.nv_base
    rows: dict[str, list[np.ndarray]] = {k: [] for k in ("q", "v", "a", "pos", "quat", "vlin", "vang", "grasp", "L_b", "L_bm", "L_p")}
    for k in range(len(t)):
        x = Xs[:, k]
        q = problem.configuration(x).full().ravel()
        v = problem.velocity(x, p).full().ravel()
        a = problem.dynamics(x, Us[:, k], p).full().ravel()[layout.ns :]
        pin.framesForwardKinematics(m, d, q)
        R = d.oMi[1].rotation
        lin = np.array([v[0], v[1], 0.0]) if layout.planar else v[0:3]
        ang = np.array([0.0, 0.0, v[2]]) if layout.planar else v[3:6]
        split = momentum_split(chaser, q, v)
        rows["q"].append(q[chaser.nq_base :])
        rows["v"].append(v[nb:])
        rows["a"].append(a)
        rows["pos"].append(d.oMi[1].translation.copy())
        rows["quat"].append(matrix_to_quat(R))
        rows["vlin"].append(R @ lin)
        rows["vang"].append(R @ ang)
        rows["grasp"].append(d.oMf[fid].translation.copy())
        rows["L_b"].append(split.L_b)
        rows["L_bm"].append(split.L_bm)
        rows["L_p"].append(split.L_p)
    S = {k: np.array(v) for k, v in rows.items()}

    def tau_of_t(time_s: float) -> np.ndarray:
        return sol.U @ tr.interpolation_matrix(np.array([time_s / tf]))[0]

    q0 = problem.configuration(outcome.x0).full().ravel()
    target = outcome.target
    verification = verify_plan(
        chaser,
        target,
        q0,
        outcome.v0,
        tf,
        tau_of_t,
        {"q_arm": S["q"], "v_arm": S["v"], "tau": Us.T},
        tol,
        outcome.request.limits(chaser),
    )
    status, text = _status(outcome)
    if status == "solved" and not verification.passed:
        status, text = "verification_failed", "; ".join(verification.failures)

    g_pos, g_vel, g_axis = target.grasp(tf)
    st0 = target.state
    L_t = outcome.L_t
    L_b_tf, L_bm_tf = S["L_b"][-1], S["L_bm"][-1]
    Lt2 = float(L_t @ L_t)
    eq6 = bool(L_bm_tf @ L_bm_tf <= Lt2 * (1 + 1e-9) and L_bm_tf @ L_t < 0)

    # Delta v at the final configuration
    q_tf = problem.configuration(Xs[:, -1]).full().ravel()
    pin.ccrba(m, d, q_tf, np.zeros(m.nv))
    w_t = np.asarray(st0.angular_velocity, dtype=float)
    axis = w_t / np.linalg.norm(w_t) if np.linalg.norm(w_t) > 0 else np.array([0.0, 0.0, 1.0])
    I_c = float(axis @ d.Ig.inertia @ axis)
    R_sync = float(np.linalg.norm(target.com_position(tf) - d.com[0]))
    dv = delta_v(L_t, w_t, chaser.total_mass, I_c, R_sync)

    urdf = chaser.urdf_path
    try:
        urdf_s = str(urdf.relative_to(repo_root())) if urdf else "<urdf text>"
    except ValueError:
        urdf_s = str(urdf)
    s1, s2 = outcome.step1, outcome.step2
    return Plan(
        status=status,
        status_text=text,
        scenario=scenario_name,
        urdf=urdf_s,
        root_joint=chaser.root_joint,
        grasp_frame=chaser.grasp_frame,
        joint_names=chaser.arm_joint_names,
        t=t,
        q_arm=S["q"],
        v_arm=S["v"],
        tau=Us.T,
        a_arm=S["a"],
        base_position=S["pos"],
        base_orientation=S["quat"],
        base_linear_velocity=S["vlin"],
        base_angular_velocity=S["vang"],
        grasp_position=S["grasp"],
        target={
            "mass": target.body.mass,
            "inertia": np.asarray(target.body.inertia),
            "shape": target.body.shape,
            "size": list(target.body.size),
            "com_position": np.asarray(st0.com_position),
            "com_velocity": np.asarray(st0.com_velocity),
            "orientation": np.asarray(st0.orientation),
            "angular_velocity": np.asarray(st0.angular_velocity),
            "grasp_point_body": np.asarray(target.body.grasp_point_body),
            "approach_axis_body": np.asarray(target.body.approach_axis_body),
            "grasp_position_tf": g_pos,
            "grasp_velocity_tf": g_vel,
            "grasp_axis_tf": g_axis,
        },
        momentum={"L_b": S["L_b"], "L_bm": S["L_bm"], "L_p": S["L_p"], "L_t": L_t},
        final_errors={
            "position_m": verification.final_position_error_m,
            "velocity_mps": verification.final_velocity_error_mps,
            "plan_position_m": float(np.linalg.norm(S["grasp"][-1] - g_pos)),
        },
        solve={
            "method": final.method,
            "nodes": final.nodes,
            "step1_method": s1.method,
            "step1_nodes": s1.nodes,
            "step1_s": s1.solution.solve_s,
            "step2_s": s2.solution.solve_s if s2 else math.nan,
            "total_s": outcome.total_s,
            "iterations": s1.solution.iterations + (s2.solution.iterations if s2 else 0),
            "step1_iterations": s1.solution.iterations,
            "step2_iterations": s2.solution.iterations if s2 else 0,
            "step1_status": s1.solution.status,
            "step2_status": s2.solution.status if s2 else "not run",
        },
        delta_v={
            "method_mps": dv.method_mps,
            "sync_mps": dv.sync_mps,
            "r_acs_m": dv.r_acs_m,
            "sync_radius_m": dv.sync_radius_m,
            "chaser_inertia_kgm2": dv.chaser_inertia_kgm2,
        },
        verification={
            "passed": verification.passed,
            "failures": verification.failures,
            "momentum_drift_nms": verification.momentum_drift,
            "linear_momentum_drift_ns": verification.linear_momentum_drift,
            "min_clearance_m": verification.min_clearance_m,
            "closest_pair": verification.closest_pair,
            "limit_excess": verification.limit_excess,
            "tolerances": asdict(tol or VerifyTolerances()),
        },
        extra={
            "tf_s": tf,
            "L_b_tf_norm": float(np.linalg.norm(L_b_tf)),
            "L_b_tf_ratio": float(np.linalg.norm(L_b_tf) / math.sqrt(Lt2)) if Lt2 > 0 else math.nan,
            "eq6_satisfied": eq6,
            "peak_torque_nm": np.abs(Us).max(axis=1),
            "kinetic_energy_tf_j": float(problem.kinetic_energy(Xs[:, -1], p)),
            "omega_b_tf_deg_s": float(np.degrees(np.linalg.norm(S["vang"][-1]))),
        },
    )


def plan_request(
    planner: Planner,
    inp: PlanInput,
    name: str,
    tol: VerifyTolerances | None = None,
    *,
    time_limit_s: float | None = None,
) -> Plan:
    """Solve and verify one request."""
    outcome = planner.solve(inp, time_limit_s=time_limit_s)
    return build_plan(planner, outcome, name, tol)

