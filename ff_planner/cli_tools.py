"""The ff-planner sub-commands beyond planning: replay and record (bags, with
rosbags), bench (methods side by side, verified), simulate (the closed loop) and
sweep (many drawn cases). ff_planner.cli parses the arguments and calls these."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

from ff_planner.errors import UsageError
from ff_planner.outcomes import EXIT_NO_PLAN, EXIT_OK

__all__ = ["writable", "cmd_replay", "cmd_record", "cmd_bench", "cmd_simulate", "cmd_sweep"]


def writable(flag: str, path: str | None) -> None:
    """Refuse (UsageError, exit 2) an output path that could not be written, before any work:
    a folder, a file that exists read-only, or a parent folder that cannot be created or
    written (an unwritable ``--output`` was a traceback after the plan)."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{flag} {path}: is a folder, not a file")
    if p.exists() and not os.access(p, os.W_OK):
        raise UsageError(f"{flag} {path}: the file exists and is not writable")
    parent = p.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise UsageError(f"{flag} {path}: cannot create its folder {parent}: a part of that path is a file") from None
    except OSError as exc:
        raise UsageError(f"{flag} {path}: cannot create its folder {parent} ({exc.strerror})") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {path}: its folder {parent} is not writable")


def cmd_replay(args: argparse.Namespace) -> int:
    from ff_planner.ros.bags import replay_main

    return replay_main(Path(args.bag), rate=args.rate, clock=not args.no_clock)


def cmd_record(args: argparse.Namespace) -> int:
    from ff_planner.ros.bags import DEFAULT_RECORD_TOPICS, record_main

    topics = None
    if args.topic:
        unknown = [t for t in args.topic if t not in DEFAULT_RECORD_TOPICS]
        if unknown:
            raise UsageError(f"--topic: unknown topics {unknown}; known: {sorted(DEFAULT_RECORD_TOPICS)}")
        topics = {t: DEFAULT_RECORD_TOPICS[t] for t in args.topic}
    return record_main(Path(args.output), duration_s=args.duration, topics=topics)


def cmd_bench(args: argparse.Namespace) -> int:
    from ff_planner.bench import BENCH_SCENARIOS, DEFAULT_METHODS, MethodSpec, markdown_table, run_bench, write

    methods = list(DEFAULT_METHODS)
    if args.method:
        methods = [MethodSpec.parse(item) for item in args.method]
    if args.repeat < 1:
        raise UsageError(f"--repeat must be >= 1, got {args.repeat}")
    say = (lambda _text: None) if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    result = run_bench(args.scenario or list(BENCH_SCENARIOS), methods, repeat=args.repeat, slsqp=not args.no_slsqp, say=say)
    js, md = write(result, Path(args.output))
    print(markdown_table(result))
    print(f"wrote {js} and {md}")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:

    from ff_planner.plan import json_safe
    from ff_planner.sim import SimSettings, load_noise
    from ff_planner.sim.study import ScenarioRig

    def say(text: str) -> None:
        if not args.quiet:
            print(f"[ff-planner] {text}", file=sys.stderr, flush=True)

    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    writable("--output", args.output)
    writable("--plot", args.plot)
    settings = SimSettings(
        tracking_rate_hz=args.tracking_rate_hz,
        latency_s=args.latency,
        engine=args.engine or ("mujoco" if args.through_capture else "pinocchio"),
        through_capture=args.through_capture,
        approach=args.approach,
        preload_reference=args.preload_reference,
    ).checked()
    noise = load_noise(args.noise)
    say(f"setting up {args.scenario} (nominal plan: the truth of the simulation) ...")
    rig = ScenarioRig(args.scenario, progress=say)
    settings = dataclasses.replace(settings, capture=rig.capture)  # the scenario's capture section
    say(f"run: seed {args.seed}, noise {noise.name}, re-planning at {settings.tracking_rate_hz:g} Hz, {settings.engine} plant")
    result = rig.run(noise, settings, args.seed)
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(json_safe(result.to_dict()), indent=1) + "\n")
    say(f"wrote {out}")
    runs = [result]
    if args.plot:
        from ff_planner.sim.plots import plot_simulation

        if settings.tracking_rate_hz > 0:
            say("the same seed open loop, for the figure ...")
            runs.append(rig.run(noise, dataclasses.replace(settings, tracking_rate_hz=0.0), args.seed))
        plot_simulation(runs, args.plot)
        say(f"wrote {args.plot}")
    for r in runs:
        mode = f"tracking at {r.settings.tracking_rate_hz:g} Hz" if r.settings.tracking_rate_hz > 0 else "open loop"
        if r.contact is None:
            print(f"{mode:<20}: no contact, the first plan failed: {r.failure}")
            continue
        c = r.contact
        used = sum(p.used for p in r.replans)
        print(
            f"{mode:<20}: contact at t = {c.time_s:.2f} s, {100 * c.position_error_m:.2f} cm, {100 * c.velocity_error_mps:.2f} cm/s, "
            f"{c.axis_error_deg:.2f} deg; {used} of {len(r.replans)} plans used"
        )
        if r.capture is not None:
            print(f"{'capture':<20}: {'closed' if r.capture.success else 'failed: ' + r.capture.reason}")
        if r.post_capture is not None:
            p = r.post_capture
            print(
                f"{'after locking':<20}: stack {p.stack_rate_deg_s:.4f} deg/s after {p.duration_s:.0f} s, peak joint torque "
                f"{p.peak_joint_torque_nm:.1f} N m{' (back-driven)' if p.joints_back_driven else ''}, "
                f"base turned {p.base_attitude_excursion_deg:.2f} deg, {p.momentum_to_absorb_nms:.3g} N m s to absorb"
            )
            a = p.attitude_control
            if a is not None:
                done = f"at rest after {a.time_s:.1f} s" if a.time_s is not None else f"not at rest: {a.reason}"
                print(
                    f"{'attitude control':<20}: wheels ({a.wheel_torque_nm:g} N m, {a.wheel_momentum_nms:g} N m s each) {done}, "
                    f"{a.absorbed_nms:.3g} N m s absorbed, the stack at rest {p.stabilisation_time_s:.1f} s after contact"
                    if p.stabilisation_time_s is not None
                    else f"{'attitude control':<20}: wheels ({a.wheel_torque_nm:g} N m, {a.wheel_momentum_nms:g} N m s each) {done}"
                )
            elif p.stabilisation_time_s is not None:
                print(f"{'attitude control':<20}: not needed: the stack at rest {p.stabilisation_time_s:.1f} s after contact")
    return EXIT_OK if result.contact is not None else EXIT_NO_PLAN


def cmd_sweep(args: argparse.Namespace) -> int:
    from ff_planner.sim import SimSettings, load_noise
    from ff_planner.sim.sweep import ProgressBar, run_sweep, summarize_sweep, write_sweep

    def say(text: str) -> None:
        if not args.quiet:
            print(f"[ff-planner] {text}", file=sys.stderr, flush=True)

    if args.cases < 1:
        raise UsageError(f"--cases must be >= 1, got {args.cases}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    settings = SimSettings(tracking_rate_hz=args.tracking_rate_hz, latency_s=args.latency).checked()
    noise = load_noise(args.noise)
    backend = f"ray ({args.ray})" if args.ray else "local processes"
    workers = args.workers or min(args.cases, os.cpu_count() or 1)
    say(f"{args.cases} cases of {args.scenario}, seed {args.seed}, noise {noise.name}, on {workers} {backend} (each worker plans the truth first)")
    bar = ProgressBar(args.cases) if not args.quiet else None
    outcomes = run_sweep(
        args.scenario,
        args.cases,
        noise,
        seed=args.seed,
        settings=settings,
        workers=workers,
        ray_address=args.ray,
        on_case=(lambda o: bar.update(o.captured)) if bar is not None else None,
    )
    summary = summarize_sweep(outcomes, scenario=str(args.scenario), noise=noise, seed=args.seed, settings=settings)
    for path in write_sweep(summary, outcomes, args.output, backend=backend):
        say(f"wrote {path}")
    g, v = summary["grasp_error_m"], summary["grasp_velocity_error_mps"]
    line = f"{summary['captured']} of {summary['cases']} captured ({100 * summary['success_rate']:.1f} %)"
    if g["median"] is not None:
        line += (
            f"; contact error median / 95 % / max {1000 * g['median']:.2f} / {1000 * g['p95']:.2f} / {1000 * g['max']:.2f} mm, "
            f"{1000 * v['median']:.2f} / {1000 * v['p95']:.2f} / {1000 * v['max']:.2f} mm/s"
        )
    print(line)
    return 0
