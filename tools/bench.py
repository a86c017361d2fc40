"""Benchmark the planner on the bundled scenarios: NLP build, step 1, step 2, verification.

usage: .venv/bin/python tools/bench.py [--repeat N] [--method M] [--nodes N]
Prints a table (median over repeats after the first, cold run shown apart). Thread counts
are fixed (OMP_NUM_THREADS=1 unless set): IPOPT/MUMPS is faster and repeatable that way here.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--method", default="chebyshev_lobatto")
    ap.add_argument("--nodes", type=int, default=30)
    args = ap.parse_args()
    print(f"method {args.method}, {args.nodes} nodes, OMP_NUM_THREADS={os.environ['OMP_NUM_THREADS']}")
    print(
        f"{'scenario':<18} {'run':<6} {'status':<8} {'t_f[s]':>7} {'it1':>4} {'it2':>4} "
        f"{'step1[s]':>9} {'step2[s]':>9} {'verify[s]':>9} {'total[s]':>9}"
    )
    for name in ("paper_sc_target", "paper_vega_rb"):
        sc = load_scenario(config_dir() / "scenarios" / f"{name}.yaml")
        chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
        service = PlanningService(chaser, PlannerSettings(method=args.method, nodes=args.nodes, step1_nodes=sc.problem.step1_nodes))
        print(f"{name:<18} build  NLPs built in {service.warm_up():.1f} s")
        request = request_from_scenario(sc, chaser)
        warm = []
        for r in range(args.repeat + 1):
            t0 = time.perf_counter()
            plan = service.plan(request, name=name)
            wall = time.perf_counter() - t0
            s = plan.solve
            verify_s = wall - s.total_s  # sampling, verification and assembly
            row = (s.step1_s, s.step2_s, verify_s, wall)
            label = "cold" if r == 0 else f"#{r}"
            print(
                f"{name:<18} {label:<6} {plan.status:<8} {plan.tf:7.2f} {s.step1_iterations:4d} {s.step2_iterations:4d} "
                f"{row[0]:9.2f} {row[1]:9.2f} {row[2]:9.2f} {row[3]:9.2f}"
            )
            if r:
                warm.append(row)
        if warm:
            med = [statistics.median(c) for c in zip(*warm, strict=True)]
            print(f"{name:<18} median {'':<8} {'':>7} {'':>4} {'':>4} {med[0]:9.2f} {med[1]:9.2f} {med[2]:9.2f} {med[3]:9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
