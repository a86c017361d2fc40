#!/usr/bin/env python3
"""The fast-core decision study (issue #23, item 1): candidate cores side by side with the
paper's method on both paper cases, in one run, each solution replayed independently.

Candidates (each a cold step 1 (min torque) and a step 2 (Bolza) warm from it, from the same
first guess: the chaser coasting over the scenario's t_f guess, else the reaching guess):

* ``paper``: the planner's default, the paper's method: step 1 trapezoidal (20 nodes, the
  smooth-minimum clearance row), step 2 one Chebyshev-Lobatto segment of 30 nodes, exact
  Hessians (``ff_planner.ocp.nlp.TranscribedNLP``, from the NLP cache);
* ``cheb_gn``: the same with step 2's Hessian the objective's alone (``clearance_hessian:
  objective``: no second derivative of the dynamics);
* ``shoot_exact`` / ``shoot_gn``: direct multiple shooting, RK4 on piecewise-linear torques
  (``ff_planner.ocp.shooting.ShootingNLP``, ``--grids``: 20 intervals x 4 RK4 steps), exact or
  objective-only Hessian, both steps on the same grid;
* ``trap_shoot_gn``: the paper's trapezoidal step 1, then ``shoot_gn``'s step 2 from it.
* ``cheb20``: the paper's method with 20 Chebyshev-Lobatto nodes in step 2 instead of 30;
* ``hp_cheb``: step 2 on 36 nodes in five Chebyshev-Lobatto segments of 7 intervals that share
  their ends (``ff_planner.transcription.hp_chebyshev``: a block-banded KKT system);
* ``trap_sqp``: the paper's trapezoidal step 1, then the same shooting problem in stage-wise
  form (``ff_planner.ocp.stagewise``): SQP (CasADi ``sqpmethod``) with HPIPM's Riccati QP, the
  generalized Gauss-Newton Hessian, the RK4 stage and its Jacobian compiled
  (``ff_planner.ocp.compiled``), the clearances as one smooth-minimum row per knot.

Reported per case and candidate (medians over ``--repeat`` solves of each step from the same
guess; IPOPT is deterministic here, so only the times vary): iterations and seconds of each
step, where step 2's time went (IPOPT's calls of the Jacobian, the Hessian, the other
functions, and the rest: linear algebra and bookkeeping), t_f, the Bolza cost,
|L_b(t_f)| / |L_t|, and an independent replay of the solution's torques (numeric Pinocchio
ABA, RK4 at 1 ms, the torque as the candidate defines it between its nodes) at contact: the
grasp frame's distance from the grasp point and the speed mismatch.

    .venv/bin/python tools/core_study.py --repeat 5 --output out/bench/core_study.md
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ff_planner.model import load_chaser
from ff_planner.momentum import momentum_split
from ff_planner.ocp.nlp import NLPSolution, TranscribedNLP
from ff_planner.ocp.shooting import ShootingNLP, time_split
from ff_planner.ocp.stagewise import StagewiseNLP
from ff_planner.paths import config_dir
from ff_planner.planner import Planner, default_tf_guess
from ff_planner.request import CaptureRequest
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.target import TargetMotion
from ff_planner.transcription.base import Transcription

CASES = ("paper_sc_target", "paper_vega_rb")
PIPELINES = {
    "paper": ("trapezoidal", "chebyshev"),
    "cheb_gn": ("trapezoidal", "chebyshev_gn"),
    "shoot_exact": ("shooting_exact", "shooting_exact"),
    "shoot_gn": ("shooting_objective", "shooting_objective"),
    "trap_shoot_gn": ("trapezoidal", "shooting_objective"),
    "trap_sqp": ("trapezoidal", "stagewise_sqp"),
    "cheb20": ("trapezoidal", "nlp:chebyshev_lobatto:20"),
    "hp_cheb": ("trapezoidal", "nlp:hp_chebyshev:36"),
}
"""Candidate -> (step 1, step 2): the paper's trapezoidal step 1 (exact Hessian), a Chebyshev
step 2 with the exact (``chebyshev``) or the objective's Hessian (``chebyshev_gn``), a
shooting step with either Hessian, or ``nlp:METHOD:NODES``: the default step 2 on another
transcription or node count (exact Hessian, compiled node functions)."""
CANDIDATES = tuple(PIPELINES)
REPLAY_STEP_S = 0.001
REPLAN_DELAY_S, REPLAN_SPIN = 0.2, 1.02
"""The warm re-plan's newer estimate: the target 0.2 s later, its spin rate x 1.02 (as ``make
bench``'s re-plan rows)."""
STEP1_MAX_ITER = 300
"""A shooting step 1 is stopped after this many iterations (the trapezoidal one needs 12-15)."""


@dataclass
class Row:
    case: str
    candidate: str
    build_s: float = math.nan
    step1: str = ""
    step1_s: float = math.nan
    step2: str = ""
    step2_s: float = math.nan
    split: dict[str, float] = field(default_factory=dict)
    tf: float = math.nan
    cost: float = math.nan
    lb_ratio: float = math.nan
    replay_mm: float = math.nan
    replay_mm_s: float = math.nan
    note: str = ""
    warm: str = ""
    """The warm re-plan (target 0.2 s later, spin x 1.02) from this solution: iterations, median s."""


def replay(planner: Planner, x0: np.ndarray, p_target: np.ndarray, torque: Callable[[float], np.ndarray], tf: float) -> tuple[float, float]:
    """Grasp position and velocity mismatch at t_f (m, m/s) of the chaser driven by ``torque``
    from x0: numeric Pinocchio ABA, RK4 at ``REPLAY_STEP_S`` on the configuration manifold."""
    problem, chaser = planner.problem, planner.chaser
    model, data = chaser.model, chaser.model.createData()
    q = np.asarray(problem.configuration(x0, p_target).full()).ravel()
    v = np.asarray(problem.velocity(x0, p_target).full()).ravel()
    nb = chaser.nv_base

    def acc(qq: np.ndarray, vv: np.ndarray, t: float) -> np.ndarray:
        return pin.aba(model, data, qq, vv, np.concatenate([np.zeros(nb), torque(t)]))

    n = int(math.ceil(tf / REPLAY_STEP_S))
    h, t = tf / n, 0.0
    for _ in range(n):
        a1 = acc(q, v, t)
        v2 = v + a1 * h / 2
        a2 = acc(pin.integrate(model, q, v * h / 2), v2, t + h / 2)
        v3 = v + a2 * h / 2
        a3 = acc(pin.integrate(model, q, v2 * h / 2), v3, t + h / 2)
        v4 = v + a3 * h
        a4 = acc(pin.integrate(model, q, v3 * h), v4, t + h)
        q = pin.integrate(model, q, h / 6 * (v + 2 * v2 + 2 * v3 + v4))
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        t += h
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    fid = chaser.grasp_frame_id()
    g_pos, g_vel, _axis, _w = (np.asarray(z.full()).ravel() for z in problem.target_grasp(tf, tf, p_target))
    tool_v = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    rows = slice(0, 2) if problem.layout.planar else slice(0, 3)
    return float(np.linalg.norm((data.oMf[fid].translation - g_pos)[rows])), float(np.linalg.norm((tool_v - g_vel)[rows]))


def newer_request(request: CaptureRequest, tf: float, delay_s: float = REPLAN_DELAY_S, spin: float = REPLAN_SPIN) -> CaptureRequest:
    """The request with the target as seen ``delay_s`` later (its state at t = 0 of the first
    plan, whose t_f is ``tf``, moved on) and its spin rate times ``spin``: a newer estimate."""
    state = request.target_state
    if request.state_at_tf:  # the given state is at contact: rewind it by the first plan's t_f
        state = dataclasses.replace(state, t=tf)
    seen = TargetMotion(request.target_body, state).retimed(delay_s).state
    newer = dataclasses.replace(seen, angular_velocity=spin * np.asarray(seen.angular_velocity, dtype=float))
    return dataclasses.replace(request, target_state=newer, state_at_tf=False)


def lb_ratio(planner: Planner, x: np.ndarray, p_target: np.ndarray, L_t: np.ndarray) -> float:
    q = np.asarray(planner.problem.configuration(x, p_target).full()).ravel()
    v = np.asarray(planner.problem.velocity(x, p_target).full()).ravel()
    return float(np.linalg.norm(momentum_split(planner.chaser, q, v).L_b) / np.linalg.norm(L_t))


def timed(solve: Callable[[], NLPSolution], repeat: int) -> tuple[NLPSolution, float]:
    """The solution and the median wall time of ``repeat`` solves (one, if it fails)."""
    times, sol = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        sol = solve()
        times.append(time.perf_counter() - t0)
        if not sol.success:
            break
    assert sol is not None
    return sol, statistics.median(times)


def first_step(solve: Callable[[np.ndarray], NLPSolution], guess: Callable[[str], np.ndarray], repeat: int) -> tuple[NLPSolution, float, str]:
    """Step 1 from the coasting guess, else the reaching one: (solution, median s, which)."""
    sol, seconds, kind = None, math.nan, "coasting"
    for kind in ("coasting", "reaching"):
        X1 = guess(kind)
        sol, seconds = timed(lambda: solve(X1), repeat)  # noqa: B023 - called at once
        if sol.success:
            break
    assert sol is not None
    return sol, seconds, kind


def run_case(case: str, candidates: list[str], repeat: int, say: Callable[[str], None], grid: tuple[int, int] = (20, 2)) -> list[Row]:
    sc = load_scenario(config_dir() / "scenarios" / f"{case}.yaml")
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    settings = PlannerSettings(nodes=sc.problem.nodes, step1_nodes=sc.problem.step1_nodes)
    service = PlanningService(chaser, settings)
    service.warm_up()
    planner: Planner = service.planner
    request = request_from_scenario(sc, chaser)
    prep = planner.prepare(request)
    tf0 = request.tf_guess_s or default_tf_guess(request.tf_min_s, request.tf_max_s)
    nlp1 = planner.nlp(settings.step1_key)
    assert isinstance(nlp1, TranscribedNLP), "step 1 is trapezoidal"
    args = (prep.bounds, prep.p_target, prep.kappa, prep.margin)
    nu = prep.bounds.u_limit.size

    def guesser(tau: np.ndarray) -> Callable[[str], np.ndarray]:
        def guess(kind: str) -> np.ndarray:
            make = planner.coasting_guess if kind == "coasting" else planner.reaching_guess
            return make(prep.x0, prep.p_target, tau, tf0)

        return guess

    rows = []
    for cand in candidates:
        on_grid = not PIPELINES[cand][1].startswith(("chebyshev", "nlp:"))
        row = Row(case, f"{cand} {grid[0]}x{grid[1]}" if on_grid else cand)
        say(f"{case}: {row.candidate} ...")
        first_kind, second_kind = PIPELINES[cand]
        t0 = time.perf_counter()
        step1: TranscribedNLP | ShootingNLP
        step2: TranscribedNLP | ShootingNLP | StagewiseNLP
        if first_kind == "trapezoidal":
            step1 = nlp1
        else:
            hessian = first_kind.split("_")[1]
            step1 = ShootingNLP(
                planner.problem, "min_torque", intervals=grid[0], substeps=grid[1], hessian=hessian,
                clearance_rows=settings.step1_clearance_rows, tol=settings.step1_tol, max_iter=STEP1_MAX_ITER,
            )  # fmt: skip
        if second_kind.startswith("nlp:"):
            _, method, nodes = second_kind.split(":")
            step2 = planner.nlp(settings.step2_key._replace(method=method, nodes=int(nodes)))
        elif second_kind.startswith("chebyshev"):
            step2 = planner.nlp(settings.step2_key._replace(clearance_hessian="objective") if second_kind.endswith("gn") else settings.step2_key)
        elif second_kind == "stagewise_sqp":
            step2 = StagewiseNLP(
                planner.problem, "bolza", intervals=grid[0], substeps=grid[1], solver="sqp_hpipm", compiled=True,
                clearance_rows="smooth_min", tol=settings.step2_tol, on_build=say,
            )  # fmt: skip
        else:
            hessian = second_kind.split("_")[1]
            step2 = ShootingNLP(
                planner.problem, "bolza", intervals=grid[0], substeps=grid[1], hessian=hessian,
                clearance_rows=settings.clearance_rows, tol=settings.step2_tol,
            )  # fmt: skip
        row.build_s = time.perf_counter() - t0
        tau1 = step1.transcription.tau if isinstance(step1, TranscribedNLP) else step1.tau
        tau2 = step2.transcription.tau if isinstance(step2, TranscribedNLP) else step2.tau
        s1, row.step1_s, kind = first_step(lambda X1: step1.solve(*args, X1, np.zeros((nu, step1.N)), tf0), guesser(tau1), repeat)  # noqa: B023
        row.step1 = f"{s1.iterations} it ({kind})" if s1.success else f"{s1.status} ({kind})"
        if not s1.success:
            rows.append(row)
            continue
        if isinstance(step1, TranscribedNLP):
            X2 = s1.X @ step1.transcription.interpolation_matrix(tau2).T
            U2 = s1.U @ step1.transcription.control_interpolation_matrix(tau2).T
        else:
            X2, U2 = s1.X, s1.U
        s2, row.step2_s = timed(lambda: step2.solve(*args, X2, U2, s1.tf), repeat)  # noqa: B023 - called at once
        row.split = step2.time_split() if isinstance(step2, StagewiseNLP) else time_split(step2.solver, s2.solve_s)
        torque: Callable[[float], np.ndarray]
        if isinstance(step2, TranscribedNLP):

            def torque(t: float, s2: NLPSolution = s2, tr: Transcription = step2.transcription) -> np.ndarray:
                return (s2.U @ tr.control_interpolation_matrix(np.array([min(max(t / s2.tf, 0.0), 1.0)])).T).ravel()

        else:

            def torque(t: float, s2: NLPSolution = s2, sh2: ShootingNLP | StagewiseNLP = step2) -> np.ndarray:
                return sh2.torque(s2.U, s2.tf, np.array([t]))[:, 0]

        row.step2 = f"{s2.iterations} it" if s2.success else f"{s2.status} ({s2.iterations} it)"
        row.tf, row.cost = s2.tf, s2.objective
        row.lb_ratio = lb_ratio(planner, s2.X[:, -1], prep.p_target, prep.L_t)
        row.replay_mm, row.replay_mm_s = (1000 * e for e in replay(planner, prep.x0, prep.p_target, torque, s2.tf))
        if isinstance(step2, StagewiseNLP):
            prep2 = planner.prepare(newer_request(request, s2.tf))
            args2 = (prep2.bounds, prep2.p_target, prep2.kappa, prep2.margin)
            X3 = step2.rollout(prep2.x0, s2.U, s2.tf, prep2.p_target)
            s3, warm_s = timed(lambda: step2.solve(*args2, X3, s2.U, s2.tf), repeat)  # noqa: B023 - called at once
            row.warm = f"{s3.iterations} it, {warm_s:.3f} s" + ("" if s3.success else f" ({s3.status})") + f", t_f {s3.tf:.3f} s"
        say(
            f"  step 1 {row.step1} {row.step1_s:.3f} s, step 2 {row.step2} {row.step2_s:.3f} s, t_f {row.tf:.3f} s, "
            f"J {row.cost:.4f}, |L_b|/|L_t| {row.lb_ratio:.4f}, replay {row.replay_mm:.3f} mm / {row.replay_mm_s:.3f} mm/s"
            + (f", warm re-plan {row.warm}" if row.warm else "")
        )
        rows.append(row)
    return rows


def table(rows: list[Row]) -> str:
    head = [
        "case", "candidate", "build s", "step 1", "step 1 s", "step 2", "step 2 s",
        "step 2: Jacobian / Hessian / other f / IPOPT or QP s", "t_f s", "J", "|L_b|/|L_t|", "replay mm", "replay mm/s", "warm re-plan",
    ]  # fmt: skip
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        sp = r.split
        jac = sp.get("nlp_jac_g", 0) + sp.get("nlp_jac_fg", 0)
        own = sp.get("ipopt", 0) + sp.get("QP", 0)
        other = sum(v for k, v in sp.items() if k not in ("nlp_jac_g", "nlp_jac_fg", "nlp_hess_l", "ipopt", "QP"))
        split = f"{jac:.2f} / {sp.get('nlp_hess_l', 0):.2f} / {other:.2f} / {own:.2f}" if sp else "-"
        out.append(
            f"| {r.case} | {r.candidate} | {r.build_s:.1f} | {r.step1} | {r.step1_s:.3f} | {r.step2} | {r.step2_s:.3f} | {split} | "
            f"{r.tf:.3f} | {r.cost:.4f} | {r.lb_ratio:.4f} | {r.replay_mm:.3f} | {r.replay_mm_s:.3f} | {r.warm or '-'} |"
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="solves of each step per candidate (medians)")
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    ap.add_argument("--candidates", nargs="+", default=list(CANDIDATES), choices=CANDIDATES)
    ap.add_argument("--grids", nargs="+", default=["20x4"], help="shooting grids: intervals x RK4 steps each")
    ap.add_argument("--output", type=Path, default=Path("out/bench/core_study.md"))
    args = ap.parse_args(argv)
    rows: list[Row] = []
    grids = [tuple(int(n) for n in g.split("x")) for g in args.grids]
    for case in args.cases:
        chebyshev = [c for c in args.candidates if PIPELINES[c][1].startswith("chebyshev")]
        shooting = [c for c in args.candidates if c not in chebyshev]
        rows += run_case(case, chebyshev, args.repeat, lambda s: print(s, flush=True))
        for grid in grids:
            rows += run_case(case, shooting, args.repeat, lambda s: print(s, flush=True), grid=(grid[0], grid[1]))
    text = table(rows)
    print(text)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text("# The fast-core decision study (tools/core_study.py)\n\n" + text + "\n")
    args.output.with_suffix(".json").write_text(json.dumps([r.__dict__ for r in rows], indent=1, default=float))
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
