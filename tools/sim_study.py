"""Closed-loop study: both paper scenarios, many seeds, tracking against open loop.

usage: .venv/bin/python tools/sim_study.py [--seeds 20] [--rate 2] [--noise default] [--output out/sim_study]
For every scenario and seed, ``ff-planner simulate``'s run with re-planning at ``--rate`` and
the same seed open loop; writes one result file per run (``<scenario>_<seed>_<mode>.json``),
``summary.json`` and ``summary.md`` (median and worst contact errors, captures within 1 cm
and 1 cm/s; with ``--through-capture``, MuJoCo plants and the post-capture columns: grips
closed, whether servo locking sufficed, the stack's rate and momentum after locking, the
locking transient, the reaction wheels' time), and ``contact_errors.png``. ``make sim-study``
runs it with ``--through-capture``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ff_planner.paths import config_dir
from ff_planner.plan import json_safe
from ff_planner.sim import SimSettings, load_noise
from ff_planner.sim.study import ScenarioRig, markdown_post_capture, markdown_summary, summarize, write_summary

SCENARIOS = ("paper_sc_target", "paper_vega_rb")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--rate", type=float, default=2.0)
    ap.add_argument("--noise", default="default")
    ap.add_argument("--scenario", action="append", help="bundled scenario name (repeatable; default: both paper cases)")
    ap.add_argument("--output", default="out/sim_study")
    ap.add_argument(
        "--through-capture",
        action="store_true",
        help="MuJoCo plants, and on past contact: grip, servo-lock, reaction wheels (the post-capture columns)",
    )
    args = ap.parse_args()
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    noise = load_noise(args.noise)
    if args.through_capture:
        settings = SimSettings(tracking_rate_hz=args.rate, engine="mujoco", through_capture=True).checked()
    else:
        settings = SimSettings(tracking_rate_hz=args.rate).checked()
    results = []
    start = time.monotonic()
    for name in args.scenario or SCENARIOS:
        rig = ScenarioRig(config_dir() / "scenarios" / f"{name}.yaml")
        settings = replace(settings, capture=rig.capture)  # the scenario's capture section
        for seed in range(args.seeds):
            for r in rig.run_both(noise, settings, seed):
                results.append(r)
                mode = "tracking" if r.settings.tracking_rate_hz > 0 else "open_loop"
                (out / f"{name}_{seed}_{mode}.json").write_text(json.dumps(json_safe(r.to_dict())) + "\n")
                c = r.contact
                text = "no plan" if c is None else f"{1000 * c.position_error_m:.1f} mm, {1000 * c.velocity_error_mps:.1f} mm/s"
                print(f"[{time.monotonic() - start:7.0f} s] {name} seed {seed:2d} {mode:<9}: {text}", file=sys.stderr, flush=True)
            write_summary(summarize(results), out)
    summary = summarize(results)
    js, md = write_summary(summary, out)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, name in zip(axes, args.scenario or SCENARIOS, strict=False):
        for mode, marker in (("tracking", "o"), ("open loop", "x")):
            runs = [r for r in results if r.scenario == name and (r.settings.tracking_rate_hz > 0) == (mode == "tracking") and r.contact]
            pos = [1000 * r.contact.position_error_m for r in runs if r.contact]
            vel = [1000 * r.contact.velocity_error_mps for r in runs if r.contact]
            ax.scatter(pos, vel, marker=marker, label=mode)
        ax.axvline(10, color="k", ls=":")
        ax.axhline(10, color="k", ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("contact position error [mm]")
        ax.set_ylabel("contact velocity error [mm/s]")
        ax.set_title(f"{name}: {args.seeds} seeds, noise {noise.name}")
        ax.legend()
    fig.tight_layout()
    fig.savefig(out / "contact_errors.png", dpi=110)
    print(markdown_summary(summary))
    print(markdown_post_capture(summary))
    print(f"wrote {js}, {md} and {out / 'contact_errors.png'} in {time.monotonic() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
