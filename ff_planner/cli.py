"""``ff-planner``: the command line of ff_planner.

Subcommands:
  model    print a chaser model (sizes, joints, limits, masses) and check its bridge functions
  preview  load the default chaser, print the paper's initial state (Eq. 13) with the
           pre-loaded base momentum (Eq. 12) and its split (Eq. 4-5); plans nothing
  plan     plan a capture approach for a scenario, verify it, write the plan file (and a plot)
  replay   publish a recorded bag (MCAP or sqlite3) with /clock (100 Hz) into a running ROS 2 graph
  record   record the planner node's inputs, outputs, /diagnostics and /clock into a rosbag2 (sqlite3, written as it goes)
  bench    time and verify the planner's methods side by side
  simulate one capture in closed loop (noisy estimates, re-planning, tracking controller, plant)
  sweep    a robustness study: many closed-loop captures on drawn estimate errors, on local
           processes or a Ray cluster (summary.json, errors.png, success.png)

Exit codes of ``plan``: 0 a plan was found and written; 2 the input is invalid (one line on
stderr naming the file and field); 3 no feasible plan (the plan file is still written, its
``status`` says why).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ff_planner import cli_tools
from ff_planner.cli_tools import writable
from ff_planner.errors import BridgeError, FFPlannerError, UsageError
from ff_planner.model.robot import Chaser
from ff_planner.model.symbolic import to_numpy
from ff_planner.outcomes import EXIT_ENVIRONMENT, EXIT_INVALID, EXIT_NO_PLAN, EXIT_OK, outcome_of  # noqa: F401 - the exit codes, re-exported
from ff_planner.paths import config_dir
from ff_planner.window import DEFAULT_STRETCH_TF_MAX_S, VERDICT_ITERATIONS

__all__ = ["main"]

# The paper's initial arm configuration, Eq. 13, deg.
PAPER_Q_ARM0_DEG = (-60.0, 45.0, 45.0, -30.0)
# The paper's generic S/C target: Izz 579.28 kg m^2 in a flat spin of -5 deg/s about z.
PAPER_SC_TARGET_IZZ = 579.28
PAPER_TARGET_RATE_DEG_S = -5.0
SHOOTING_KNOTS = 21
"""Knots of ``--method shooting`` unless ``--nodes`` says otherwise (20 intervals x 4 RK4 steps)."""
MAX_CLI_WINDOW_S = 3600.0
"""Largest ``plan --window-s``, s (``window.window_horizon_s``: one target revolution at most
only for a chaser at rest)."""
MAX_CLI_STRETCH_TF_S = 3600.0
"""Largest ``plan --stretch-tf-max``, s (the node's ``stretch_tf_max_s`` has the same bound)."""
MAX_CLI_VERDICT_ITERATIONS = 100_000
"""Largest ``plan --verdict-iterations`` (a window search runs at most 4 attempts of 2
step-1 starts of 150 iterations: more is no budget at all)."""


def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--urdf",
        default=str(config_dir() / "urdf" / "chaser_planar.urdf"),
        help="chaser URDF (default: the bundled planar chaser of the paper)",
    )
    p.add_argument("--root-joint", choices=("planar", "free_flyer"), default="planar")
    p.add_argument("--grasp-frame", default="grasp_tool")


def _load(args: argparse.Namespace) -> Chaser:
    from ff_planner.model import load_chaser

    return load_chaser(args.urdf, args.root_joint, args.grasp_frame)


def _nlp_cache_line() -> str:
    from ff_planner.ocp.nlp_cache import NLPCache, cache_enabled

    if not cache_enabled():
        return "off (FF_PLANNER_NLP_CACHE)"
    cache = NLPCache()
    entries = cache.entries() if cache.root.is_dir() else []
    used = sum(size for _, size, _ in entries)
    return f"{cache.root} ({len(entries)} entries, {used / 1e9:.2f} of {cache.max_bytes / 1e9:.1f} GB)"


def _print_model(chaser: Chaser) -> None:
    m = chaser.model
    print(f"chaser URDF   : {chaser.urdf_path}")
    print(f"root joint    : {chaser.root_joint} (nq={m.nq}, nv={m.nv})")
    print(f"total mass    : {chaser.total_mass:.2f} kg")
    print(f"grasp frame   : {chaser.grasp_frame}")
    print(f"bridge cache  : {chaser.symbolic.directory}")
    print(f"NLP cache     : {_nlp_cache_line()}")
    print("arm joints    :  name        lower[deg]  upper[deg]  rate[deg/s]  torque[N m]")
    for i, name in enumerate(chaser.arm_joint_names):
        print(
            f"                {name:<10} {np.degrees(chaser.q_arm_lower[i]):10.1f}"
            f"  {np.degrees(chaser.q_arm_upper[i]):10.1f}  {np.degrees(chaser.v_arm_limit[i]):11.1f}"
            f"  {chaser.tau_arm_limit[i]:11.1f}"
        )
    print("bodies        :  name        mass[kg]   Izz[kg m^2] (about the body's centre of mass)")
    for j in range(1, m.njoints):
        inertia = m.inertias[j]
        body = next(f.name for f in m.frames if f.parentJoint == j and f.type == pin.FrameType.BODY)
        print(f"                {body:<10} {inertia.mass:9.2f}   {inertia.inertia[2, 2]:9.4f}")


def _cmd_model(args: argparse.Namespace) -> int:
    chaser = _load(args)
    _print_model(chaser)
    rng = np.random.default_rng(0)
    q, v = chaser.random_state(rng)
    tau = rng.normal(size=chaser.model.nv)
    a_sym = to_numpy(chaser.symbolic.aba(q, v, tau)).ravel()
    a_num = pin.aba(chaser.model, chaser.model.createData(), q, v, tau)
    print(f"bridge check  : |aba_casadi - pin.aba| = {np.abs(a_sym - a_num).max():.2e} at a random state")
    return 0


def _preview_scenario(path: str) -> int:
    """``preview --scenario F``: the scenario's chaser, its pre-load (Eq. 12) and momentum
    split at t_0, the reach bound against the grasp point's distance, and the prechecks'
    verdict; no NLP is built."""
    from ff_planner.model import load_chaser
    from ff_planner.momentum import momentum_split, momentum_to_balance, preload_base_velocity
    from ff_planner.prechecks import infeasibility, reach_bound
    from ff_planner.scenario import load_scenario, request_from_scenario

    sc = load_scenario(path)
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    request = request_from_scenario(sc, chaser)
    print(f"ff_planner PREVIEW of {path} ({sc.name}): the state at t_0 and the prechecks; nothing is planned (use `ff-planner plan`).\n")
    _print_model(chaser)
    motion = request.target_motion
    L_t = momentum_to_balance(chaser, request.q0, motion)
    v0 = preload_base_velocity(chaser, request.q0, L_t)
    split = momentum_split(chaser, request.q0, v0)
    data = chaser.model.createData()
    pin.framesForwardKinematics(chaser.model, data, request.q0)
    pin.centerOfMass(chaser.model, data, request.q0)
    tool = data.oMf[chaser.grasp_frame_id()].translation
    com = np.array(data.com[0])
    w_b = v0[chaser.base_angular_velocity_indices]
    when = "at contact (state_time t_f)" if request.state_at_tf else "at t_0 (state_time t0)"
    grasp, _, _ = motion.grasp(0.0)
    rate = np.degrees(np.linalg.norm(motion.state.angular_velocity))
    print(f"\ntarget        : {sc.target.body.shape}, {sc.target.body.mass:g} kg, spinning {rate:.3f} deg/s; its pose is {when}")
    print(f"  target momentum L_t       : {np.round(L_t, 4).tolist()} N m s (world, about the centre of mass of chaser and target together)")
    print(f"  pre-loaded base rate w_b  : {np.round(np.degrees(w_b), 4).tolist()} deg/s (Eq. 12: L_c = -L_t, P = 0)")
    parts = " / ".join(str(np.round(x, 4).tolist()) for x in (split.L_b, split.L_bm, split.L_p))
    print(f"  L_b / L_bm / L_p at t_0   : {parts} N m s")
    print(f"  grasp frame at t_0        : ({tool[0]:.4f}, {tool[1]:.4f}, {tool[2]:.4f}) m (world)")
    away = float(np.linalg.norm(grasp - com))
    print(f"  grasp point of the pose   : ({grasp[0]:.4f}, {grasp[1]:.4f}, {grasp[2]:.4f}) m, {away:.3f} m from the chaser's centre of mass")
    print(f"  reach bound               : {reach_bound(chaser):.3f} m from the centre of mass (no configuration reaches farther)")
    findings = infeasibility(chaser, request)
    if findings:
        print("prechecks     : surely infeasible as posed:")
        for f in findings:
            print(f"  - {f}")
        return EXIT_NO_PLAN
    print("prechecks     : pass (no bound rules the capture out; only planning says whether it exists)")
    return 0


def _cmd_preview(args: argparse.Namespace) -> int:
    from ff_planner.momentum import momentum_split, preload_base_velocity

    if args.scenario:
        return _preview_scenario(args.scenario)
    writable("--output", args.output)
    chaser = _load(args)
    print("ff_planner PREVIEW - the paper's initial state only; nothing is planned here (use `ff-planner plan`).")
    print("This loads the chaser, builds its symbolic model, and evaluates the paper's t_0 state.\n")
    _print_model(chaser)
    if chaser.n_arm != len(PAPER_Q_ARM0_DEG):
        print(f"\n(the paper's Eq. 13 is for a 4-DOF arm; this arm has {chaser.n_arm}: stopping here)")
        return 0
    q0 = chaser.configuration(np.radians(PAPER_Q_ARM0_DEG))
    L_t = np.array([0.0, 0.0, PAPER_SC_TARGET_IZZ * np.radians(PAPER_TARGET_RATE_DEG_S)])
    v0 = preload_base_velocity(chaser, q0, L_t)
    split = momentum_split(chaser, q0, v0)
    data = chaser.model.createData()
    pin.framesForwardKinematics(chaser.model, data, q0)
    tool = data.oMf[chaser.grasp_frame_id()].translation
    w_b = v0[chaser.base_angular_velocity_indices]
    print("\nPaper's initial state (Eq. 12-13), generic S/C target (Izz 579.28 kg m^2, -5 deg/s):")
    print(f"  arm angles phi_0          : {list(PAPER_Q_ARM0_DEG)} deg")
    print(f"  grasp frame at t_0        : ({tool[0]:.4f}, {tool[1]:.4f}, {tool[2]:.4f}) m (world)")
    print(f"  target momentum L_t       : {np.round(L_t, 3).tolist()} N m s")
    print(f"  pre-loaded base rate w_b  : {np.round(np.degrees(w_b), 4).tolist()} deg/s")
    print(f"  L_b  = H~_b w_b           : {np.round(split.L_b, 4).tolist()} N m s")
    print(f"  L_bm = H~_bm dphi         : {np.round(split.L_bm, 4).tolist()} N m s")
    print(f"  L_p  = r_g x P            : {np.round(split.L_p, 4).tolist()} N m s")
    print(f"  linear momentum P         : {np.round(split.P, 6).tolist()} N s")
    print(f"  L_c + L_t                 : {np.round(split.L + L_t, 6).tolist()} N m s (should be 0)")
    if args.output:
        out = Path(args.output)
        out.parent.mkdir(parents=True, exist_ok=True)
        record = {
            "kind": "ff_planner.preview",
            "note": "preview: the initial state only, no plan was computed",
            "urdf": str(chaser.urdf_path),
            "root_joint": chaser.root_joint,
            "q0": q0.tolist(),
            "v0": v0.tolist(),
            "grasp_position_t0": tool.tolist(),
            "L_t": L_t.tolist(),
            "L_b": split.L_b.tolist(),
            "L_bm": split.L_bm.tolist(),
            "L_p": split.L_p.tolist(),
        }
        out.write_text(json.dumps(record, indent=2) + "\n")
        print(f"\nwrote {out}")
    return 0


def _process_age_s() -> float | None:
    """Seconds since this process started (Linux: /proc), None where that cannot be read."""
    try:
        ticks = os.sysconf("SC_CLK_TCK")
        start = float(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19]) / ticks
        uptime = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None
    return max(0.0, uptime - start)


def _cmd_plan(args: argparse.Namespace) -> int:
    from ff_planner.model import load_chaser
    from ff_planner.scenario import load_scenario, request_from_scenario
    from ff_planner.service import METHODS, PlannerSettings, PlanningService

    def say(text: str) -> None:
        if not args.quiet:
            print(f"[ff-planner] {text}", file=sys.stderr, flush=True)

    writable("--output", args.output)
    writable("--plot", args.plot)
    scenario = load_scenario(args.scenario)
    if args.method is not None and args.method not in METHODS:
        raise UsageError(f"--method must be one of {list(METHODS)}, got {args.method!r}")
    from ff_planner.request_schema import check as check_field

    for flag, name, value in (("--nodes", "nodes", args.nodes), ("--sample-period", "sample_period_s", args.sample_period)):
        reason = None if value is None else check_field(name, value)
        if reason is not None:  # the bounds of the scenario file, the node's parameters and CaptureRequest.checked
            raise UsageError(f"{flag} {reason}")
    if not (math.isfinite(args.window_s) and 0 <= args.window_s <= MAX_CLI_WINDOW_S):
        raise UsageError(f"--window-s must be in [0, {MAX_CLI_WINDOW_S:g}] s, got {args.window_s}")
    if not (math.isfinite(args.stretch_tf_max) and 0 <= args.stretch_tf_max <= MAX_CLI_STRETCH_TF_S):
        raise UsageError(f"--stretch-tf-max must be in [0, {MAX_CLI_STRETCH_TF_S:g}] s, got {args.stretch_tf_max}")
    if not 0 <= args.verdict_iterations <= MAX_CLI_VERDICT_ITERATIONS:
        raise UsageError(f"--verdict-iterations must be in [0, {MAX_CLI_VERDICT_ITERATIONS}], got {args.verdict_iterations}")
    say(f"scenario {scenario.name}: {scenario.description}")
    begun = time.monotonic()
    started = _process_age_s()
    chaser = load_chaser(scenario.chaser.urdf, scenario.chaser.root_joint, scenario.chaser.grasp_frame)
    model_s = time.monotonic() - begun
    method = args.method or "chebyshev_lobatto"
    settings = PlannerSettings(
        method=method,  # type: ignore[arg-type]  # checked against METHODS above
        nodes=args.nodes or (SHOOTING_KNOTS if method == "shooting" else scenario.problem.nodes),
        step1_nodes=scenario.problem.step1_nodes,
        verbose=args.verbose,
        # the shooting QP is a third as long with one smooth-minimum row per knot (same optima)
        clearance_rows="smooth_min" if method == "shooting" else "pairs",
    )
    service = PlanningService(chaser, settings, progress=say)
    request = request_from_scenario(scenario, chaser)
    planning_begun = time.monotonic()
    if args.sample_period is not None:
        request = dataclasses.replace(request, sample_period_s=args.sample_period)
    if args.window_s > 0:
        from ff_planner.window import window_horizon_s

        horizon = window_horizon_s(request, args.window_s)
        say(f"capture window: the earliest start within {horizon:.1f} s of the scenario's state time (--window-s {args.window_s:g})")
        plan = service.plan_window(
            request,
            horizon_s=horizon,
            name=scenario.name,
            stretch_tf_max_s=args.stretch_tf_max,
            verdict_iterations=args.verdict_iterations or None,
        )
    else:
        plan = service.plan(request, name=scenario.name)
    # the NLPs are built (or loaded) on the way, only if the prechecks let the plan through
    nlp_s = sum(float(getattr(service.planner.nlp(k), "build_s", 0.0)) for k in service.planner.built)
    planning_s = time.monotonic() - planning_begun - nlp_s
    writing_begun = time.monotonic()
    plan.save(args.output)
    say(f"wrote {args.output}")
    if args.plot:
        from ff_planner.plots import plot_plan

        plot_plan(plan, args.plot)
        say(f"wrote {args.plot}")
    writing_s = time.monotonic() - writing_begun
    e, err, solve, dv = plan.summary, plan.final_errors, plan.solve, plan.delta_v

    def wall_line() -> None:
        # the whole process, broken down: what came before this command's work (interpreter,
        # imports), the model, the NLPs, the planning (solve and the rest: prechecks, window
        # search, sampling, verification), writing
        before = started or 0.0
        total = before + (time.monotonic() - begun)
        solve_s = solve.total_s if len(plan.t) >= 2 else 0.0
        rest = max(0.0, planning_s - solve_s)
        print(
            f"wall time     : {total:.1f} s so far = start-up {before:.1f} + model {model_s:.1f} + NLPs {nlp_s:.1f} + solve {solve_s:.1f}"
            f" + prechecks, search, sampling and verification {rest:.1f} + writing {writing_s:.1f} s"
        )

    print(f"status        : {plan.status} ({plan.status_text})")
    if len(plan.t) < 2:  # refused before any solve: there is no trajectory to summarise
        for reason in plan.diagnosis:
            print(f"diagnosis     : {reason}")
        wall_line()
        return EXIT_NO_PLAN
    if plan.window is not None:
        print(f"start         : {plan.start_offset_s:.2f} s after the scenario's state time (capture window)")
    print(f"t_f           : {plan.tf:.2f} s")
    print(f"|L_b(t_f)|    : {e.L_b_tf_norm:.3f} N m s = {100 * e.L_b_tf_ratio:.2f} % of |L_t|; Eq. 6 {'holds' if e.eq6_satisfied else 'fails'}")
    print(f"peak torques  : {np.round(e.peak_torque_nm, 2).tolist()} N m")
    print(f"grasp error   : {100 * err.position_m:.3f} cm, {100 * err.velocity_mps:.3f} cm/s (re-simulated)")
    print(f"solve         : {solve.step1_s:.2f} s + {solve.step2_s:.2f} s, {solve.iterations} iterations, {solve.total_s:.1f} s of solver")
    print(f"delta v       : method {dv.method_mps:.4f} m/s, synchronisation {dv.sync_mps:.4f} m/s (physical model)")
    print(f"                method {dv.paper_model.method_mps:.4f} m/s, synchronisation {dv.paper_model.sync_mps:.4f} m/s (paper model)")
    wall_line()
    return EXIT_OK if plan.solved else EXIT_NO_PLAN


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ff-planner",
        description=__doc__.split("\n")[0],
        epilog="exit codes: 0 done; 2 invalid input (one line on stderr naming the file and field); 3 no feasible plan or capture\n"
        "(plan, preview --scenario, simulate); 4 the environment (the Pinocchio -> CasADi bridge: make setup; a compiler, a package).\n"
        "`ff-planner COMMAND --help` for each command's options and an example.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p_model = sub.add_parser("model", help="print a chaser model and check its bridge functions")
    _add_model_args(p_model)
    p_model.set_defaults(func=_cmd_model)
    p_prev = sub.add_parser(
        "preview",
        help="a scenario's (or the paper's) initial state, pre-load, momentum split and prechecks (no planning)",
        epilog="exit codes: 0 shown (with --scenario: the prechecks pass); 2 invalid input; 3 the prechecks rule the capture out\n"
        "example: ff-planner preview --scenario config/scenarios/paper_vega_rb.yaml",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_model_args(p_prev)
    p_prev.add_argument("--scenario", help="a scenario YAML: its chaser, pre-load, reach bound and prechecks (the chaser options are then unused)")
    p_prev.add_argument("--output", help="write the evaluated initial state as JSON here (the paper's state only)")
    p_prev.set_defaults(func=_cmd_preview)
    p_plan = sub.add_parser(
        "plan",
        help="plan, verify and write a capture approach",
        epilog="exit codes: 0 a plan was found, verified and written; 2 the input is invalid (one line naming the file and field,\n"
        "an unwritable --output too, before any planning); 3 no feasible plan (the plan file is still written: its status and\n"
        "diagnosis say why); 4 the environment (the bridge missing or failing)\n"
        "examples:\n"
        "  ff-planner plan --scenario config/scenarios/paper_sc_target.yaml --output out/plan.json --plot out/plan.png\n"
        "  ff-planner plan --scenario my_t0_scenario.yaml --output out/plan.json --window-s 120",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p_plan.add_argument("--scenario", required=True, help="scenario YAML (see config/scenarios/)")
    p_plan.add_argument("--output", required=True, help="plan file to write (JSON)")
    p_plan.add_argument("--plot", help="also draw the plan into this PNG")
    p_plan.add_argument(
        "--method",
        help="step 2: chebyshev_lobatto (default, the paper's), shooting (RK4 multiple shooting by SQP, planar chasers, "
        "about 4x faster; its first use compiles the chaser's stage, ~1 min), hp_chebyshev, hp_radau (both experimental) or trapezoidal",
    )
    p_plan.add_argument("--nodes", type=int, help="step-2 nodes (default: the scenario's; 21 knots for shooting)")
    p_plan.add_argument("--sample-period", type=float, help="largest spacing of the plan file's samples, s (default: the scenario's, 0.01)")
    p_plan.add_argument(
        "--window-s",
        type=float,
        default=0.0,
        help="search the earliest capture start within this many seconds of the scenario's state time (a pre-loaded chaser "
        "turns, so the scene does not repeat after one target revolution; needs target.state_time: t0); "
        "0: plan the given start only (default)",
    )
    p_plan.add_argument(
        "--stretch-tf-max",
        type=float,
        default=DEFAULT_STRETCH_TF_MAX_S,
        help="with --window-s: the t_f bound of a stretched approach (a start within the window reaching the grasp point's "
        f"next pass beyond it), as the node's stretch_tf_max_s; at most the scenario's tf_max_s: that bound "
        f"(default {DEFAULT_STRETCH_TF_MAX_S:g} s)",
    )
    p_plan.add_argument(
        "--verdict-iterations",
        type=int,
        default=VERDICT_ITERATIONS,
        help="with --window-s: while no step 1 has converged, answer infeasible once the step-1 starts have run this many "
        f"IPOPT iterations in all, the first attempt's starts always run (default {VERDICT_ITERATIONS}); 0: no budget, every attempt runs",
    )
    p_plan.add_argument("--verbose", action="store_true", help="show IPOPT's iteration log")
    p_plan.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p_plan.set_defaults(func=_cmd_plan)
    p_rep = sub.add_parser("replay", help="publish a bag with /clock (for a node with use_sim_time)")
    p_rep.add_argument("bag", help="bag folder (MCAP), e.g. test/data/gnc_sc_estimates")
    p_rep.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    p_rep.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p_rep.set_defaults(func=cli_tools.cmd_replay)
    p_rec = sub.add_parser("record", help="record ff_planner's inputs, outputs, /diagnostics and /clock into a rosbag2 (sqlite3, written as it goes)")
    p_rec.add_argument("output", help="bag folder to create")
    p_rec.add_argument("--duration", type=float, default=30.0, help="seconds to record")
    p_rec.add_argument("--topic", action="append", help="topic to record (repeatable; default: all of DEFAULT_RECORD_TOPICS)")
    p_rec.set_defaults(func=cli_tools.cmd_record)
    p_bench = sub.add_parser("bench", help="time and verify the planner's methods side by side (what `make bench` runs)")
    p_bench.add_argument("--scenario", action="append", help="bundled scenario name (repeatable; default: both paper cases and the 3D one)")
    p_bench.add_argument(
        "--method",
        action="append",
        help="METHOD:NODES[:smooth=EPS][:gn] to compare, e.g. hp_radau:31:smooth=1e-5:gn (repeatable; default: the paper's and the candidates)",
    )
    p_bench.add_argument("--repeat", type=int, default=5, help="solves per (scenario, method); the table gives medians")
    p_bench.add_argument("--no-slsqp", action="store_true", help="skip the SLSQP stand-in for fmincon (minutes)")
    p_bench.add_argument("--output", default="out/bench", help="folder for bench.json and bench.md")
    p_bench.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p_bench.set_defaults(func=cli_tools.cmd_bench)
    p_sim = sub.add_parser("simulate", help="a capture in closed loop: noisy estimates, re-planning, tracking controller, Pinocchio or MuJoCo plant")
    p_sim.add_argument("--scenario", required=True, help="scenario YAML (see config/scenarios/)")
    p_sim.add_argument("--noise", default="default", help="noise model: default, none, or a YAML file (see ff_planner.sim.noise)")
    p_sim.add_argument("--tracking-rate-hz", type=float, default=2.0, help="re-planning rate, Hz (0: open loop, one plan)")
    p_sim.add_argument("--latency", type=float, default=0.3, help="a plan starts this long after its request, s")
    p_sim.add_argument("--seed", type=int, default=0, help="seed of the estimate errors")
    p_sim.add_argument(
        "--engine",
        default=None,
        choices=("pinocchio", "mujoco"),
        help="the true plant's physics: pinocchio (the planner's library) or mujoco (MuJoCo reads the URDF and integrates on its own); "
        "default pinocchio, mujoco with --through-capture",
    )
    p_sim.add_argument(
        "--through-capture", action="store_true", help="go on past contact (mujoco): the grip closes, the joints lock, the stack is followed"
    )
    p_sim.add_argument("--approach", default="method", choices=("method", "naive"), help="method (pre-load, Bolza) or naive (at rest, min torque)")
    p_sim.add_argument(
        "--preload-reference",
        default="stack",
        choices=("stack", "origin"),
        help="the GNC pre-loads the chaser against the target's angular momentum about the stack's centre of mass "
        "(default) or about the origin (Eq. 12 as written; differs for a drifting target only)",
    )
    p_sim.add_argument("--output", required=True, help="result file to write (JSON, schema ff_planner.sim/2)")
    p_sim.add_argument("--plot", help="also draw the errors over time, with and without tracking, into this PNG")
    p_sim.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p_sim.set_defaults(func=cli_tools.cmd_simulate)
    p_sw = sub.add_parser("sweep", help="a robustness study: many closed-loop captures, each on drawn estimate errors, on local cores or Ray")
    p_sw.add_argument("--scenario", required=True, help="scenario YAML (see config/scenarios/)")
    p_sw.add_argument("--cases", type=int, required=True, help="number of cases")
    p_sw.add_argument("--noise", default="default", help="noise model whose magnitudes are the cases' 1-sigma errors: default, none, or a YAML file")
    p_sw.add_argument("--workers", type=int, help="local processes or Ray actors (default: the cores, at most the cases)")
    p_sw.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run on the Ray cluster at ADDRESS (e.g. ray://head:10001, auto), or 'local' for a Ray instance on this machine",
    )
    p_sw.add_argument("--seed", type=int, default=0, help="seed of the drawn errors (the same seed gives the same summary on any backend)")
    p_sw.add_argument(
        "--tracking-rate-hz", type=float, default=0.0, help="re-planning rate, Hz (default 0: open loop, the plan made on the first estimate)"
    )
    p_sw.add_argument("--latency", type=float, default=0.3, help="a plan starts this long after its request, s")
    p_sw.add_argument("--output", required=True, help="folder for summary.json, timings.json, errors.png and success.png")
    p_sw.add_argument("--quiet", action="store_true", help="no progress bar or lines on stderr")
    p_sw.set_defaults(func=cli_tools.cmd_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except FFPlannerError as exc:
        outcome = outcome_of(exc)
        if outcome.exit_code == EXIT_ENVIRONMENT:
            hint = " (make setup builds the bridge)" if isinstance(exc, BridgeError) else ""
            print(f"ff-planner {args.command}: {outcome.kind}: {exc}{hint}", file=sys.stderr)
        else:
            print(f"ff-planner {args.command}: {exc}", file=sys.stderr)
        return outcome.exit_code


if __name__ == "__main__":
    sys.exit(main())
