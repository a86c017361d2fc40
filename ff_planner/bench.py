"""``ff-planner bench``: the planner's methods side by side on the bundled scenarios.

For each scenario and method, one ``PlanningService`` is built (the time its NLPs took to be
ready is reported apart, with whether they were derived or loaded from the NLP cache,
``ff_planner.ocp.nlp_cache``), then the request is planned ``repeat`` times; every plan is verified by
the usual open-loop re-simulation (``ff_planner.verify``), and the table gives the medians
of the solve times (step 1, step 2, total: IPOPT wall time, without sampling and
verification), the iterations, the re-simulated grasp error at contact and
|L_b(t_f)| / |L_t|. The solves are deterministic, so only the times vary between repeats.

A stand-in for the paper's MATLAB fmincon toolchain solves the same step-1 NLP (the
trapezoidal min-torque problem, the same bounds and start) with ``scipy.optimize``'s SLSQP,
with exact CasADi gradients and constraint Jacobians (not finite differences, which is what
fmincon's default would use and which would be slower still); it is timed once, since it
runs for minutes, and its result is not re-simulated (step 1 is only a guess).

Threads: IPOPT with MUMPS runs single-threaded unless the user set otherwise (importing
``ff_planner`` sets ``THREAD_VARIABLES`` to 1 where unset, see ``ff_planner``), which is faster
and repeatable on this machine class; the values in force are recorded in the JSON.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ff_planner import THREAD_VARIABLES, thread_settings
from ff_planner.errors import UsageError
from ff_planner.model import load_chaser
from ff_planner.ocp.nlp import TranscribedNLP
from ff_planner.paths import config_dir
from ff_planner.request import CaptureRequest
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService

__all__ = ["BENCH_SCENARIOS", "MethodSpec", "BenchRow", "DEFAULT_METHODS", "THREAD_VARIABLES", "run_bench", "markdown_table", "slsqp_step1"]

@dataclass(frozen=True)
class MethodSpec:
    """One column of the comparison: a step-2 transcription, its node count and the solver
    options of ``PlannerSettings`` that are not the defaults."""

    label: str
    method: str
    nodes: int
    control_smoothing: float = 0.0
    clearance_hessian: str = "exact"
    clearance_rows: str = "pairs"
    step1_clearance_rows: str = "smooth_min"

    @classmethod
    def parse(cls, text: str) -> MethodSpec:
        """``METHOD:NODES[:smooth=EPS][:gn][:smin][:s1pairs]``, e.g.
        ``hp_radau:60:smooth=1e-5:gn:smin`` (``gn``: the Gauss-Newton clearance Hessian;
        ``smin``: step 2 with one clearance row per node, the smooth minimum of the pairs;
        ``s1pairs``: step 1 with one row per pair, as the paper's method, instead of the
        default smooth minimum)."""
        parts = text.split(":")
        if len(parts) < 2 or not parts[1].isdigit():
            raise UsageError(f"--method wants METHOD:NODES[:smooth=EPS][:gn][:smin], e.g. hp_radau:60:smooth=1e-5:gn:smin; got {text!r}")
        smoothing, hessian, rows, rows1 = 0.0, "exact", "pairs", "smooth_min"
        for opt in parts[2:]:
            if opt == "gn":
                hessian = "gauss_newton"
            elif opt == "smin":
                rows = "smooth_min"
            elif opt == "s1pairs":
                rows1 = "pairs"
            elif opt.startswith("smooth="):
                try:
                    smoothing = float(opt.removeprefix("smooth="))
                except ValueError:
                    raise UsageError(f"--method {text!r}: smooth= wants a number, got {opt!r}") from None
            else:
                raise UsageError(f"--method {text!r}: unknown option {opt!r} (smooth=EPS, gn, smin or s1pairs)")
        return cls(text, parts[0], int(parts[1]), smoothing, hessian, rows, rows1)

    def settings(self, step1_nodes: int) -> PlannerSettings:
        return PlannerSettings(
            method=self.method,  # type: ignore[arg-type]
            nodes=self.nodes,
            step1_nodes=step1_nodes,
            control_smoothing=self.control_smoothing,
            clearance_hessian=self.clearance_hessian,  # type: ignore[arg-type]
            clearance_rows=self.clearance_rows,  # type: ignore[arg-type]
            step1_clearance_rows=self.step1_clearance_rows,  # type: ignore[arg-type]
        )


BENCH_SCENARIOS: tuple[str, ...] = ("paper_sc_target", "paper_vega_rb", "sc_target_3d")
"""The bundled scenarios ``ff-planner bench`` runs by default."""

DEFAULT_METHODS: tuple[MethodSpec, ...] = (
    MethodSpec("paper (chebyshev_lobatto, 30; clearance pairs in both steps)", "chebyshev_lobatto", 30, step1_clearance_rows="pairs"),
    MethodSpec("default (chebyshev_lobatto, 30; step 1 smooth-min clearance)", "chebyshev_lobatto", 30),
    MethodSpec("chebyshev_lobatto, 30, Gauss-Newton clearance", "chebyshev_lobatto", 30, 0.0, "gauss_newton"),
    MethodSpec("chebyshev_lobatto, 20", "chebyshev_lobatto", 20),
    MethodSpec("hp_chebyshev, 36 (five segments of 7 intervals)", "hp_chebyshev", 36),
    MethodSpec("hp_radau, 60, smoothing 1e-5, GN, smooth-min clearance", "hp_radau", 60, 1e-5, "gauss_newton", "smooth_min"),
    MethodSpec("trapezoidal, 60", "trapezoidal", 60),
    MethodSpec("shooting, 21 knots x 4 RK4 steps, SQP/HPIPM, smooth-min clearance", "shooting", 21, clearance_rows="smooth_min"),
)


@dataclass
class BenchRow:
    """One (scenario, method): medians over the repeats, and the first plan's accuracy."""

    scenario: str
    method: str
    label: str
    nodes: int
    final_nodes: int
    """Step-2 nodes of the first plan after the service's refinement (= ``nodes`` if none)."""
    build_s: float
    """Seconds to make the NLPs ready: derived (and stored), or loaded from the NLP cache."""
    nlp_source: str
    """``built``, ``loaded``, or ``built+loaded`` (one of each): where ``build_s`` went."""
    status: str
    repeats: int
    iterations: int
    step1_s: float
    step2_s: float
    total_s: float
    total_min_s: float
    total_max_s: float
    grasp_error_m: float
    grasp_velocity_error_mps: float
    file_replay_error_m: float
    L_b_ratio: float
    tf_s: float
    failed_checks: list[str] = field(default_factory=list)



def _check_value(plan: Any, name: str) -> float:
    for c in plan.verification.checks:
        if c.name == name:
            return float(c.value)
    return float("nan")


def _service_for(scenario: str, spec: MethodSpec | None) -> tuple[PlanningService, CaptureRequest]:
    """A planning service for a bundled scenario (its step-1 nodes; ``spec``'s step 2, else
    the default one) and the scenario's request."""
    sc = load_scenario(config_dir() / "scenarios" / f"{scenario}.yaml")
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    if spec is None:
        settings = PlannerSettings(step1_nodes=sc.problem.step1_nodes)
    else:
        settings = spec.settings(sc.problem.step1_nodes)
    return PlanningService(chaser, settings), request_from_scenario(sc, chaser)


def bench_method(scenario: str, spec: MethodSpec, repeat: int, say: Callable[[str], None]) -> BenchRow:
    """Build one service for ``spec`` and plan ``scenario`` ``repeat`` times."""
    service, request = _service_for(scenario, spec)
    build_s = service.warm_up()
    nlp_source = "+".join(sorted({service.planner.nlp(k).source.split("+")[0] for k in (service.settings.step1_key, service.settings.step2_key)}))
    plans = []
    for r in range(repeat):
        plan = service.plan(request, name=f"{scenario} {spec.label} #{r + 1}")
        plans.append(plan)
        say(f"  {scenario:<16} {spec.label:<32} #{r + 1}: {plan.status}, {plan.solve.total_s:.3f} s")
    first = plans[0]
    totals = [p.solve.total_s for p in plans]
    return BenchRow(
        scenario=scenario,
        method=spec.method,
        label=spec.label,
        nodes=spec.nodes,
        final_nodes=first.solve.nodes,
        build_s=build_s,
        nlp_source=nlp_source,
        status=str(first.status),
        repeats=repeat,
        iterations=first.solve.iterations,
        step1_s=statistics.median(p.solve.step1_s for p in plans),
        step2_s=statistics.median(p.solve.step2_s for p in plans),
        total_s=statistics.median(totals),
        total_min_s=min(totals),
        total_max_s=max(totals),
        grasp_error_m=_check_value(first, "grasp position"),
        grasp_velocity_error_mps=_check_value(first, "grasp velocity"),
        file_replay_error_m=_check_value(first, "file replay position"),
        L_b_ratio=float(first.summary.L_b_tf_ratio),
        tf_s=float(first.tf),
        failed_checks=[c.name for c in first.verification.checks if not c.passed],
    )


def warm_replan(scenario: str, spec: MethodSpec, repeat: int, *, spin_factor: float = 1.02, delay_s: float = 0.2) -> dict[str, Any]:
    """A re-plan on a newer estimate: the target seen ``delay_s`` later with its spin rate
    times ``spin_factor``, planned warm from the first plan (step 2 only) and, for
    comparison, cold; medians of ``repeat`` solves each, both verified."""
    import dataclasses as dc

    service, request = _service_for(scenario, spec)
    service.warm_up()
    first = service.plan(request, name=f"{scenario} first")
    later = first.target.retimed(delay_s).state
    newer = dc.replace(later, angular_velocity=spin_factor * np.asarray(later.angular_velocity, dtype=float))
    replan_request = dc.replace(request, target_state=newer, state_at_tf=False)
    warm = [service.plan(replan_request, name=f"{scenario} warm", warm_start=first) for _ in range(repeat)]
    cold = [service.plan(replan_request, name=f"{scenario} cold") for _ in range(repeat)]
    return {
        "scenario": scenario,
        "method": spec.label,
        "change": f"target {delay_s:g} s later, spin rate x {spin_factor:g}",
        "warm_total_s": statistics.median(p.solve.total_s for p in warm),
        "warm_iterations": warm[0].solve.iterations,
        "warm_started": warm[0].solve.warm_started,
        "warm_status": str(warm[0].status),
        "cold_total_s": statistics.median(p.solve.total_s for p in cold),
        "cold_iterations": cold[0].solve.iterations,
        "cold_status": str(cold[0].status),
        "tf_first_s": float(first.tf),
        "tf_warm_s": float(warm[0].tf),
        "tf_cold_s": float(cold[0].tf),
    }


def slsqp_step1(scenario: str, *, max_iter: int = 300, time_limit_s: float = 300.0) -> dict[str, Any]:
    """The step-1 NLP of ``scenario`` (trapezoidal, min torque) solved with scipy's SLSQP
    from the planner's own start (coasting guess at t_f = 20 s), exact CasADi derivatives.
    Returns its time, iterations, status, t_f and objective (IPOPT's for comparison)."""
    from scipy.optimize import Bounds, minimize

    service, request = _service_for(scenario, None)
    planner = service.planner
    nlp = planner.nlp(service.settings.step1_key)
    assert isinstance(nlp, TranscribedNLP), "step 1 is trapezoidal"
    prep = planner.prepare(request)
    tf0 = float(np.clip(20.0, request.tf_min_s, request.tf_max_s))
    X0 = planner.coasting_guess(prep.x0, prep.p_target, nlp.transcription.tau, tf0)
    w0 = nlp.decision_vector(X0, np.zeros((nlp.nu, nlp.N)), tf0)
    lbw, ubw, lbg, ubg = nlp.bounds_arrays(prep.bounds)
    params = np.concatenate([prep.p_target, prep.kappa, [prep.margin]])
    f, grad, g, jac = nlp.functions()
    eq = np.flatnonzero(lbg == ubg)
    lo = np.flatnonzero((lbg != ubg) & np.isfinite(lbg))
    hi = np.flatnonzero((lbg != ubg) & np.isfinite(ubg))

    def g_of(w: np.ndarray) -> np.ndarray:
        return np.asarray(g(w, params)).ravel()

    def j_of(w: np.ndarray) -> np.ndarray:
        return np.asarray(jac(w, params).full())

    constraints = [
        {"type": "eq", "fun": lambda w: g_of(w)[eq] - lbg[eq], "jac": lambda w: j_of(w)[eq]},
        {"type": "ineq", "fun": lambda w: np.concatenate([g_of(w)[lo] - lbg[lo], ubg[hi] - g_of(w)[hi]]),
         "jac": lambda w: np.vstack([j_of(w)[lo], -j_of(w)[hi]])},
    ]
    deadline = time.monotonic() + time_limit_s

    class _Deadline(Exception):
        pass

    def callback(_w: np.ndarray) -> None:
        if time.monotonic() > deadline:
            raise _Deadline

    ipopt = planner.solve(request)
    t0 = time.perf_counter()
    try:
        res = minimize(
            lambda w: float(f(w, params)),
            np.clip(w0, lbw, ubw),
            jac=lambda w: np.asarray(grad(w, params)).ravel(),
            bounds=Bounds(np.where(np.isfinite(lbw), lbw, -np.inf), np.where(np.isfinite(ubw), ubw, np.inf)),
            constraints=constraints,
            method="SLSQP",
            options={"maxiter": max_iter, "ftol": 1e-8},
            callback=callback,
        )
        status, iterations, tf, objective = str(res.message), int(res.nit), float(res.x[-1]), float(res.fun)
        w = res.x
    except _Deadline:
        status, iterations, tf, objective, w = f"stopped at the {time_limit_s:g} s limit", -1, float("nan"), float("nan"), w0
    wall = time.perf_counter() - t0
    gv = g_of(w)
    violation = float(np.max(np.concatenate([[0.0], lbg - gv, gv - ubg])))
    step1 = ipopt.step1.solution if ipopt.step1 is not None else None
    return {
        "scenario": scenario,
        "solver": "scipy.optimize SLSQP, exact CasADi gradients and Jacobians",
        "nlp": f"step 1: trapezoidal min-torque, {nlp.N} nodes, {w0.size} variables, {lbg.size} constraints",
        "time_s": wall,
        "iterations": iterations,
        "status": status,
        "tf_s": tf,
        "objective": objective,
        "constraint_violation": violation,
        "ipopt_time_s": step1.solve_s if step1 else float("nan"),
        "ipopt_iterations": step1.iterations if step1 else -1,
        "ipopt_tf_s": step1.tf if step1 else float("nan"),
        "ipopt_objective": step1.objective if step1 else float("nan"),
    }


def run_bench(
    scenarios: Sequence[str],
    methods: Sequence[MethodSpec] = DEFAULT_METHODS,
    *,
    repeat: int = 5,
    slsqp: bool = True,
    say: Callable[[str], None] = print,
) -> dict[str, Any]:
    """All (scenario, method) rows, the SLSQP stand-in per planar scenario, and the set-up."""
    threads = thread_settings()
    rows = []
    for scenario in scenarios:
        for spec in methods:
            say(f"[bench] {scenario}: {spec.label} ...")
            try:
                rows.append(bench_method(scenario, spec, repeat, say))
            except UsageError as exc:  # a method that does not take this chaser (shooting on 3D)
                say(f"  skipped: {exc}")
    replans = []
    for scenario in scenarios:
        say(f"[bench] {scenario}: warm re-plan ({methods[0].label}) ...")
        replans.append(warm_replan(scenario, methods[0], repeat))
    stand_in = []
    if slsqp:
        for scenario in scenarios:
            if scenario.startswith("paper_"):
                say(f"[bench] {scenario}: step 1 with SLSQP (the fmincon stand-in) ...")
                stand_in.append(slsqp_step1(scenario))
    return {
        "schema": "ff_planner.bench/1",
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()},
        "threads": threads,
        "repeat": repeat,
        "rows": [asdict(r) for r in rows],
        "warm_replan": replans,
        "slsqp_step1": stand_in,
    }


def _nodes(row: dict[str, Any]) -> str:
    final = row.get("final_nodes", row["nodes"])
    return str(row["nodes"]) if final == row["nodes"] else f"{row['nodes']} → {final}"


def markdown_table(result: dict[str, Any]) -> str:
    """The bench result as the Markdown the README quotes."""
    lines = [
        f"Median of {result['repeat']} solves each; solve = IPOPT wall time (step 1 + step 2), without sampling and "
        f"verification; grasp error = open-loop re-simulation at contact; threads {result['threads']}.",
        "",
        "| scenario | method | nodes | status | it | step 1 [s] | step 2 [s] | total [s] (min-max) | grasp error "
        "[mm, mm/s] | file replay [mm] | \\|L_b(t_f)\\|/\\|L_t\\| | NLPs ready [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['scenario']} | {r['label']} | {_nodes(r)} | {r['status']} | {r['iterations']} | {r['step1_s']:.3f} | "
            f"{r['step2_s']:.3f} | {r['total_s']:.3f} ({r['total_min_s']:.3f}-{r['total_max_s']:.3f}) | "
            f"{1000 * r['grasp_error_m']:.4f}, {1000 * r['grasp_velocity_error_mps']:.4f} | {1000 * r['file_replay_error_m']:.3f} | "
            f"{100 * r['L_b_ratio']:.2f} % | {r['build_s']:.1f} ({r.get('nlp_source', 'built')}) |"
        )
    if result.get("warm_replan"):
        lines += [
            "",
            "Re-plan on a newer estimate, warm (step 2 from the previous plan) against cold (both steps):",
            "",
            "| scenario | method | change | warm [s] (it, status) | cold [s] (it, status) | t_f first / warm / cold [s] |",
            "|---|---|---|---|---|---|",
        ]
        for w in result["warm_replan"]:
            lines.append(
                f"| {w['scenario']} | {w['method']} | {w['change']} | {w['warm_total_s']:.3f} ({w['warm_iterations']}, {w['warm_status']}) | "
                f"{w['cold_total_s']:.3f} ({w['cold_iterations']}, {w['cold_status']}) | "
                f"{w['tf_first_s']:.3f} / {w['tf_warm_s']:.3f} / {w['tf_cold_s']:.3f} |"
            )
    if result["slsqp_step1"]:
        lines += [
            "",
            "Step 1 alone, the fmincon stand-in against IPOPT (same NLP, same start):",
            "",
            "| scenario | solver | time [s] | iterations | status | t_f [s] | objective | max violation |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for s in result["slsqp_step1"]:
            lines.append(
                f"| {s['scenario']} | {s['solver']} | {s['time_s']:.2f} | {s['iterations']} | {s['status']} | {s['tf_s']:.3f} | "
                f"{s['objective']:.5g} | {s['constraint_violation']:.1e} |"
            )
            lines.append(
                f"| {s['scenario']} | IPOPT (MUMPS), exact Hessian | {s['ipopt_time_s']:.2f} | {s['ipopt_iterations']} | | "
                f"{s['ipopt_tf_s']:.3f} | {s['ipopt_objective']:.5g} | |"
            )
    return "\n".join(lines) + "\n"


def write(result: dict[str, Any], out_dir: Path) -> tuple[Path, Path]:
    """Write ``bench.json`` and ``bench.md`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    js, md = out_dir / "bench.json", out_dir / "bench.md"
    js.write_text(json.dumps(result, indent=2))
    md.write_text(markdown_table(result))
    return js, md
