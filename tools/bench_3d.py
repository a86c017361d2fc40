#!/usr/bin/env python3
"""Time the bundled 3D scenarios as a user plans them (issue #12: "3D plans in <= 5 s").

For each scenario: one PlanningService with the scenario's own settings (nodes, step-1
nodes); a first plan loads or builds the NLPs and is not counted; then ``--repeat`` plans
of the same request, each timed two ways: the solver steps (``plan.solve.total_s``) and the
whole ``PlanningService.plan`` call (prechecks, both steps, sampling, verification). Prints
min / median / max and writes ``OUTPUT/plans_3d.md`` and ``.json``. Every timed plan must be
solved and verified; the table says so per scenario.

    .venv/bin/python tools/bench_3d.py --repeat 5 --output out/bench
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

SCENARIOS = ("sc_target_3d", "sc_tilted_spin_3d", "vega_nutating_3d")


def _stats(xs: list[float]) -> dict[str, float]:
    return {"min": min(xs), "median": statistics.median(xs), "max": max(xs)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", action="append", help=f"bundled 3D scenario (repeatable; default: {', '.join(SCENARIOS)})")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--output", default="out/bench")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")

    from ff_planner.model import load_chaser
    from ff_planner.paths import config_dir
    from ff_planner.scenario import load_scenario, request_from_scenario
    from ff_planner.service import PlannerSettings, PlanningService

    rows = []
    for name in args.scenario or SCENARIOS:
        sc = load_scenario(config_dir() / "scenarios" / f"{name}.yaml")
        chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
        service = PlanningService(chaser, PlannerSettings(nodes=sc.problem.nodes, step1_nodes=sc.problem.step1_nodes))
        request = request_from_scenario(sc, chaser)
        t0 = time.perf_counter()
        first = service.plan(request, name=name)
        print(f"[bench_3d] {name}: first plan (NLPs loaded or built) {time.perf_counter() - t0:.1f} s, {first.status}", file=sys.stderr, flush=True)
        solve, wall, statuses, iters = [], [], [], []
        for _ in range(args.repeat):
            t = time.perf_counter()
            plan = service.plan(request, name=name)
            wall.append(time.perf_counter() - t)
            solve.append(plan.solve.total_s)
            statuses.append(str(plan.status))
            iters.append(plan.solve.iterations)
        rows.append(
            {
                "scenario": name,
                "nodes": sc.problem.nodes,
                "step1_nodes": sc.problem.step1_nodes,
                "repeats": args.repeat,
                "all_verified": all(s == "solved" for s in statuses),
                "statuses": statuses,
                "tf_s": first.tf,
                "iterations": iters[0],
                "solve_s": _stats(solve),
                "plan_s": _stats(wall),
            }
        )
        r = rows[-1]
        print(
            f"[bench_3d] {name}: solve {r['solve_s']['min']:.2f} / {r['solve_s']['median']:.2f} / {r['solve_s']['max']:.2f} s, "
            f"plan {r['plan_s']['min']:.2f} / {r['plan_s']['median']:.2f} / {r['plan_s']['max']:.2f} s, verified {r['all_verified']}",
            file=sys.stderr,
            flush=True,
        )
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    threads = {k: os.environ.get(k, "") for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    (out / "plans_3d.json").write_text(json.dumps({"schema": "ff_planner.bench_3d/1", "threads": threads, "rows": rows}, indent=2))
    lines = [
        "| scenario | nodes (step 1 / 2) | t_f, s | iterations | solve min / median / max, s | plan() min / median / max, s | all verified |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s, p = r["solve_s"], r["plan_s"]
        lines.append(
            f"| {r['scenario']} | {r['step1_nodes']} / {r['nodes']} | {r['tf_s']:.3f} | {r['iterations']} | "
            f"{s['min']:.2f} / {s['median']:.2f} / {s['max']:.2f} | {p['min']:.2f} / {p['median']:.2f} / {p['max']:.2f} | "
            f"{'yes' if r['all_verified'] else 'no'} ({r['repeats']}) |"
        )
    (out / "plans_3d.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0 if all(r["all_verified"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
