"""The last step from a solve to a Plan: the status of the solver steps and verification,
the figures of merit, Delta v, and the typed Plan itself.

The pipeline (``ff_planner.service``): ``Planner.solve`` -> ``sampling.sample_solution`` ->
``verify.verify_plan`` -> ``assemble_plan``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from ff_planner.chaser_state import momentum_of
from ff_planner.fuel import DeltaV, delta_v
from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_split, momentum_to_balance, preload_base_velocity
from ff_planner.ocp.problem import CaptureProblem
from ff_planner.paths import repo_root
from ff_planner.plan import CaptureSummary, ChaserStart, FinalErrors, MomentumHistory, Plan, SolveStats
from ff_planner.planner import STEP1_BUDGET, SolveOutcome
from ff_planner.request import CaptureRequest
from ff_planner.sampling import Samples
from ff_planner.status import IPOPT_INFEASIBLE, IPOPT_STOPPED, PlanStatus
from ff_planner.target import TargetMotion, matrix_to_quat
from ff_planner.verify import Verification

__all__ = ["solver_status", "assemble_plan", "unsolved_plan", "unconverged_plan", "urdf_label"]


def solver_status(outcome: SolveOutcome) -> tuple[PlanStatus, str]:
    """The status of the solver steps alone (before verification), with its reason."""
    for step in outcome.steps:
        sol = step.solution
        if not sol.success:
            if sol.status == IPOPT_STOPPED:
                if outcome.cancelled:
                    return PlanStatus.CANCELLED, f"cancelled during the {step.method} ({step.objective_name}) step"
                return PlanStatus.TIMEOUT, f"solver time limit reached in the {step.method} ({step.objective_name}) step"
            if sol.status == STEP1_BUDGET:
                many = step.starts > 1
                guesses = ", ".join(f"{g:g}" for g in step.tf_guesses)
                starts = f"{step.starts} start{'s' if many else ''} (t_f guess{'es' if many else ''} {guesses} s)"
                return PlanStatus.INFEASIBLE, (
                    f"{step.method} ({step.objective_name}) step: no feasible point within the step-1 iteration budget from {starts}, "
                    f"{sol.iterations} iterations in the last; the most violated: {', '.join(sol.violations[:3]) or 'not recorded'}"
                )
            status = PlanStatus.INFEASIBLE if sol.status in IPOPT_INFEASIBLE else PlanStatus.NOT_CONVERGED
            starts = f" from {step.starts} starts (t_f guesses {', '.join(f'{g:g}' for g in step.tf_guesses)} s)" if step.starts > 1 else ""
            worst = f"; the most violated: {', '.join(sol.violations[:3])}" if sol.violations else ""
            return status, f"{step.method} ({step.objective_name}) step: IPOPT {sol.status} after {sol.iterations} iterations{starts}{worst}"
    if outcome.step2 is None:
        return PlanStatus.NOT_CONVERGED, "step 2 did not run"
    return PlanStatus.SOLVED, "warm-started step 2 converged" if outcome.warm_started else "both steps converged"


def urdf_label(chaser: Chaser) -> str:
    """The URDF as the plan file names it: relative to the repository root when inside it."""
    urdf = chaser.urdf_path
    if urdf is None:
        return "<urdf text>"
    try:
        return str(urdf.relative_to(repo_root()))
    except ValueError:
        return str(urdf)


def _locked_inertia(chaser: Chaser, q: np.ndarray, axis: np.ndarray) -> tuple[float, np.ndarray]:
    """(I_c along ``axis`` about the chaser's centre of mass [kg m^2], that centre [m])."""
    m, d = chaser.model, chaser.model.createData()
    pin.ccrba(m, d, q, np.zeros(m.nv))
    return float(axis @ d.Ig.inertia @ axis), np.array(d.com[0])


def _delta_v(chaser: Chaser, target: TargetMotion, q0: np.ndarray, q_tf: np.ndarray, tf: float) -> DeltaV:
    """Both Delta v models (``ff_planner.fuel``) for a capture at t_f from q0."""
    axis, _ = target.spin_axis_and_rate
    I_tf, com_tf = _locked_inertia(chaser, q_tf, axis)
    I_0, _ = _locked_inertia(chaser, q0, axis)
    return delta_v(
        momentum_to_balance(chaser, q0, target),  # the pre-load's L_t
        np.asarray(target.state.angular_velocity, dtype=float),
        chaser.total_mass,
        target.body.mass,
        I_tf,
        I_0,
        float(np.linalg.norm(target.com_position(tf) - com_tf)),
        tf,
    )


def _identity(chaser: Chaser, status: PlanStatus, text: str, name: str) -> dict[str, Any]:
    """The Plan fields that say what it is and for which chaser."""
    return {
        "status": status,
        "status_text": text,
        "scenario": name,
        "urdf": urdf_label(chaser),
        "root_joint": chaser.root_joint,
        "grasp_frame": chaser.grasp_frame,
        "joint_names": chaser.arm_joint_names,
    }


def chaser_start(chaser: Chaser, q0: np.ndarray, v0: np.ndarray, L_t: np.ndarray, measured: bool) -> ChaserStart:
    """The plan's ``ChaserStart``: h = A(q0) v0 and its difference from the Eq. 12 pre-load
    (0, -L_t) on the rows the root moves in."""
    h = momentum_of(chaser, q0, v0)
    ideal = np.concatenate([np.zeros(3), -np.asarray(L_t, dtype=float)])
    error = np.zeros(6)
    rows = chaser.momentum_rows
    error[rows] = (h - ideal)[rows]
    return ChaserStart("measured" if measured else "assumed", np.array(q0, dtype=float), np.array(v0, dtype=float), h, error)


def _solve_stats(outcome: SolveOutcome) -> SolveStats:
    final, s1, s2 = outcome.final, outcome.step1, outcome.step2
    return SolveStats(
        method=final.method,
        nodes=final.nodes,
        step1_method=s1.method if s1 else "not run",
        step1_nodes=s1.nodes if s1 else 0,
        step1_s=s1.solution.solve_s if s1 else math.nan,
        step2_s=s2.solution.solve_s if s2 else math.nan,
        total_s=outcome.total_s,
        iterations=sum(s.solution.iterations for s in outcome.steps),
        step1_iterations=s1.solution.iterations if s1 else 0,
        step2_iterations=s2.solution.iterations if s2 else 0,
        step1_status=s1.solution.status if s1 else "not run (warm start)",
        step2_status=s2.solution.status if s2 else "not run",
        warm_started=outcome.warm_started,
        tf_guesses=s1.tf_guesses if s1 else (),
        control_smoothing=final.key.smoothing,
        clearance_hessian=final.key.clearance_hessian,
        clearance_rows=final.key.clearance_rows,
        step1_clearance_rows=s1.key.clearance_rows if s1 else "",
    )


def assemble_plan(
    problem: CaptureProblem,
    outcome: SolveOutcome,
    samples: Samples,
    verification: Verification,
    name: str,
    *,
    requested_sample_period_s: float = math.nan,
) -> Plan:
    """The Plan of a sampled and verified solution; ``requested_sample_period_s``: the
    request's sample period (the samples may be denser, see ``PlanningService.plan``)."""
    chaser = problem.chaser
    target = outcome.target
    tf = float(samples.t[-1])
    status, text = solver_status(outcome)
    diagnosis: list[str] = []
    if status is PlanStatus.SOLVED and not verification.passed:
        status, text = PlanStatus.VERIFICATION_FAILED, "; ".join(verification.failures)
    if status is not PlanStatus.SOLVED:
        failed = next((s for s in outcome.steps if not s.solution.success), outcome.final)
        diagnosis = [text, *failed.solution.violations] if status is not PlanStatus.VERIFICATION_FAILED else list(verification.failures)

    g_pos, _, _ = target.grasp(tf)
    L_t = outcome.L_t
    L_b_tf, L_bm_tf = samples.L_b[-1], samples.L_bm[-1]
    Lt2 = float(L_t @ L_t)
    eq6 = bool(L_bm_tf @ L_bm_tf <= Lt2 * (1 + 1e-9) and L_bm_tf @ L_t < 0)

    q0 = problem.configuration(outcome.x0, outcome.p_target).full().ravel()
    dv = _delta_v(chaser, target, q0, samples.q_final, tf)
    start = chaser_start(chaser, q0, outcome.v0, L_t, outcome.request.v0 is not None)

    return Plan(
        **_identity(chaser, status, text, name),
        t=samples.t,
        q_arm=samples.q_arm,
        v_arm=samples.v_arm,
        tau=samples.tau,
        a_arm=samples.a_arm,
        base_position=samples.base_position,
        base_orientation=samples.base_orientation,
        base_linear_velocity=samples.base_linear_velocity,
        base_angular_velocity=samples.base_angular_velocity,
        grasp_position=samples.grasp_position,
        target=target,
        momentum=MomentumHistory(samples.L_b, samples.L_bm, samples.L_p, L_t),
        final_errors=FinalErrors(
            position_m=verification.final_position_error_m,
            velocity_mps=verification.final_velocity_error_mps,
            plan_position_m=float(np.linalg.norm(samples.grasp_position[-1] - g_pos)),
        ),
        solve=_solve_stats(outcome),
        delta_v=dv,
        verification=verification,
        summary=CaptureSummary(
            tf_s=tf,
            L_b_tf_norm=float(np.linalg.norm(L_b_tf)),
            L_b_tf_ratio=float(np.linalg.norm(L_b_tf) / math.sqrt(Lt2)) if Lt2 > 0 else math.nan,
            eq6_satisfied=eq6,
            peak_torque_nm=np.abs(samples.tau).max(axis=0),
            kinetic_energy_tf_j=float(problem.kinetic_energy(samples.X[:, -1], outcome.p_target)),
            omega_b_tf_deg_s=float(np.degrees(np.linalg.norm(samples.base_angular_velocity[-1]))),
        ),
        diagnosis=diagnosis,
        chaser_start=start,
        requested_sample_period_s=requested_sample_period_s,
    )


def unconverged_plan(chaser: Chaser, request: CaptureRequest, outcome: SolveOutcome, name: str) -> Plan:
    """The plan of a solve that did not converge, neither sampled nor verified
    (``unsolved_plan``): the solver's status and text, and the failed step's most violated
    constraints as its diagnosis (as ``assemble_plan`` gives them)."""
    status, text = solver_status(outcome)
    failed = next((s for s in outcome.steps if not s.solution.success), outcome.final)
    return unsolved_plan(chaser, request, status, text, [text, *failed.solution.violations], name, outcome)


def unsolved_plan(
    chaser: Chaser,
    request: CaptureRequest,
    status: PlanStatus,
    text: str,
    diagnosis: list[str],
    name: str,
    outcome: SolveOutcome | None = None,
) -> Plan:
    """A Plan for a request that was not solved (a pre-solve check failed, or the solve was
    cancelled): one sample, the chaser's initial state (the request's, else the Eq. 12
    pre-load) and the target, with the reasons; with ``outcome``, the statistics of the
    steps that ran (its solution is neither sampled nor verified)."""
    motion = request.target_motion
    if request.state_at_tf:
        motion = motion.retimed(request.target_state.t)
    q0 = request.q0
    L_t = momentum_to_balance(chaser, q0, motion)
    v0 = preload_base_velocity(chaser, q0, L_t) if request.v0 is None else np.asarray(request.v0, dtype=float)
    split = momentum_split(chaser, q0, v0)
    m, d = chaser.model, chaser.model.createData()
    pin.framesForwardKinematics(m, d, q0)
    R = d.oMi[1].rotation
    nb = chaser.nv_base
    lin, ang = chaser.base_velocity_world(R, v0)
    row = np.atleast_2d
    dv = _delta_v(chaser, motion, q0, q0, 0.0)  # nothing moved: the figures at t_0
    nan = math.nan
    return Plan(
        **_identity(chaser, status, text, name),
        t=np.zeros(1),
        q_arm=row(q0[chaser.nq_base :]),
        v_arm=row(v0[nb:]),
        tau=np.zeros((1, chaser.n_arm)),
        a_arm=np.zeros((1, chaser.n_arm)),
        base_position=row(d.oMi[1].translation),
        base_orientation=row(matrix_to_quat(R)),
        base_linear_velocity=row(lin),
        base_angular_velocity=row(ang),
        grasp_position=row(d.oMf[chaser.grasp_frame_id()].translation),
        target=motion,
        momentum=MomentumHistory(row(split.L_b), row(split.L_bm), row(split.L_p), L_t),
        final_errors=FinalErrors(nan, nan, nan),
        solve=_solve_stats(outcome) if outcome is not None else SolveStats("not run", 0, "not run", 0, nan, nan, 0.0, 0, 0, 0, "not run", "not run"),
        delta_v=dv,
        verification=Verification(passed=False, failures=list(diagnosis)),
        summary=CaptureSummary(nan, nan, nan, False, np.zeros(chaser.n_arm), nan, nan),
        diagnosis=list(diagnosis),
        chaser_start=chaser_start(chaser, q0, v0, L_t, request.v0 is not None),
        requested_sample_period_s=request.sample_period_s,
    )
