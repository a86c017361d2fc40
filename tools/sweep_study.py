"""The robustness sweep of issue #12, on both backends: N cases of a scenario on local
processes, then the same N cases (same seed) through a local Ray instance; checks that the
two summaries are identical and writes the figures and a markdown summary.

usage: .venv/bin/python tools/sweep_study.py [--cases 200] [--seed 0] [--workers 2]
       [--scenario config/scenarios/paper_sc_target.yaml] [--noise default]
       [--output out/sweep_study] [--docs docs]
``make sweep-study`` runs it. With ``--docs``, the figures are copied to
``DOCS/figures/sweep_<scenario>_{errors,success}.png`` and the summary to
``DOCS/sweep_<scenario>.md``. Exit status 1 if the summaries differ.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

from ff_planner.paths import config_dir
from ff_planner.sim import SimSettings, load_noise
from ff_planner.sim.sweep import ProgressBar, run_sweep, summarize_sweep, write_sweep


def _markdown(summary: dict, walls: dict[str, float], workers: int, identical: bool) -> str:
    g, v, a = summary["grasp_error_m"], summary["grasp_velocity_error_mps"], summary["axis_error_deg"]
    name = Path(summary["scenario"]).stem
    lines = [
        f"# Robustness sweep: {name}, {summary['cases']} cases",
        "",
        f"`ff-planner sweep --scenario {summary['scenario']} --cases {summary['cases']} --seed {summary['seed']} "
        f"--noise {summary['noise']['name']}` (tracking rate {summary['tracking_rate_hz']:g} Hz: "
        + ("open loop, one plan on the first estimate" if summary["tracking_rate_hz"] == 0 else "re-planning")
        + f", latency {summary['latency_s']:g} s). Each case draws its estimate errors with the noise model's magnitudes "
        "as one standard deviation (`ff_planner/sim/sweep.py`), plans on the estimate, executes the plan with the "
        "tracking controller on the Pinocchio plant and compares the grasp frame with the true grasp feature at contact.",
        "",
        "| | value |",
        "|---|---|",
        f"| cases | {summary['cases']} |",
        f"| captured (within 1 cm and 1 cm/s) | {summary['captured']} ({100 * summary['success_rate']:.1f} %) |",
        f"| no plan | {summary['no_plan']} |",
    ]
    if g["median"] is not None:
        lines += [
            f"| contact position error median / p95 / max | {1000 * g['median']:.2f} / {1000 * g['p95']:.2f} / {1000 * g['max']:.2f} mm |",
            f"| contact velocity error median / p95 / max | {1000 * v['median']:.2f} / {1000 * v['p95']:.2f} / {1000 * v['max']:.2f} mm/s |",
            f"| approach-axis error median / p95 / max | {a['median']:.2f} / {a['p95']:.2f} / {a['max']:.2f} deg |",
        ]
    lines += [
        "",
        f"Backends (both with {workers} workers on this machine): "
        + ", ".join(f"{k} {v:.0f} s" for k, v in walls.items())
        + f". The two summaries are {'identical' if identical else 'DIFFERENT'} (`summary.json` compared as text).",
        "",
        f"![contact errors](figures/sweep_{name}_errors.png)",
        "",
        f"![captures over the error magnitudes](figures/sweep_{name}_success.png)",
        "",
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenario", default=str(config_dir() / "scenarios" / "paper_sc_target.yaml"))
    ap.add_argument("--noise", default="default")
    ap.add_argument("--tracking-rate-hz", type=float, default=0.0)
    ap.add_argument("--output", default="out/sweep_study")
    ap.add_argument("--docs", help="docs folder to copy the figures and the summary into")
    args = ap.parse_args()
    noise = load_noise(args.noise)
    # the scenario as the summary names it: relative to the working directory when under it
    shown = os.path.relpath(args.scenario) if not os.path.relpath(args.scenario).startswith("..") else args.scenario
    settings = SimSettings(tracking_rate_hz=args.tracking_rate_hz).checked()
    out = Path(args.output)
    texts: dict[str, str] = {}
    walls: dict[str, float] = {}
    summaries: dict[str, dict] = {}
    for backend, address in (("local processes", None), ("ray (local)", "local")):
        print(f"== {args.cases} cases on {backend}", file=sys.stderr, flush=True)
        bar = ProgressBar(args.cases)
        t0 = time.perf_counter()
        outcomes = run_sweep(
            args.scenario, args.cases, noise, seed=args.seed, settings=settings, workers=args.workers, ray_address=address,
            on_case=bar.update_with,
        )
        walls[backend] = time.perf_counter() - t0
        summary = summarize_sweep(outcomes, scenario=shown, noise=noise, seed=args.seed, settings=settings)
        folder = out / ("local" if address is None else "ray")
        write_sweep(summary, outcomes, folder, backend=backend)
        texts[backend] = (folder / "summary.json").read_text()
        summaries[backend] = summary
    identical = len(set(texts.values())) == 1
    summary = summaries["local processes"]
    md = _markdown(summary, walls, args.workers, identical)
    (out / "summary.md").write_text(md)
    print(md)
    if args.docs:
        docs = Path(args.docs)
        name = Path(args.scenario).stem
        (docs / "figures").mkdir(parents=True, exist_ok=True)
        for fig in ("errors", "success"):
            shutil.copy(out / "local" / f"{fig}.png", docs / "figures" / f"sweep_{name}_{fig}.png")
        (docs / f"sweep_{name}.md").write_text(md)
        (docs / f"sweep_{name}_summary.json").write_text(json.dumps(json.loads(texts["local processes"]), indent=1) + "\n")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
