"""Reproduce the paper's section 5 and print the report table (markdown) with our numbers.

usage: .venv/bin/python tools/reproduce.py [--out DIR]
Plans both bundled scenarios (and, for comparison, the same with the Mayer term in rad/s),
writes plan files and figures into DIR (default out/reproduction) and prints the table that
docs/reproduction.md quotes.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import os
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.plots import plot_plan
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService

PAPER = {
    "paper_sc_target": "ideal distribution (Fig. 3b: L_b(t_f) = 0); dv 0.1 vs 0.4016 m/s",
    "paper_vega_rb": "partial distribution (Fig. 4b)",
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/reproduction")
    args = ap.parse_args()
    out = Path(args.out)
    rows = []
    service = None
    for name in ("paper_sc_target", "paper_vega_rb"):
        sc = load_scenario(config_dir() / "scenarios" / f"{name}.yaml")
        if service is None:
            chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
            service = PlanningService(chaser, PlannerSettings(nodes=sc.problem.nodes, step1_nodes=sc.problem.step1_nodes))
        base = request_from_scenario(sc, service.chaser)
        for unit in ("deg/s", "rad/s"):
            plan = service.plan(dc.replace(base, mayer_omega_unit=unit), name=name)
            tag = f"{name}{'' if unit == 'deg/s' else '_mayer_rad'}"
            plan.save(out / f"{tag}.json")
            plot_plan(plan, out / f"{tag}.png")
            e, s, v, dv = plan.summary, plan.solve, plan.verification, plan.delta_v
            rows.append(
                f"| {name} | {unit} | {plan.status} | {plan.tf:.2f} | {100 * e.L_b_tf_ratio:.2f} % | "
                f"{'yes' if e.eq6_satisfied else 'no'} | {np.round(e.peak_torque_nm, 2).tolist()} | "
                f"{1000 * plan.final_errors.position_m:.4f} mm / {1000 * plan.final_errors.velocity_mps:.4f} mm/s | "
                f"{v.momentum_drift:.1e} | {v.min_clearance_m:.3f} | "
                f"{s.step1_s:.2f} + {s.step2_s:.2f} s ({s.step1_iterations} + {s.step2_iterations} it) | "
                f"{dv.paper_model.method_mps:.4f} / {dv.paper_model.sync_mps:.4f} | {dv.method_mps:.4f} / {dv.sync_mps:.4f} |"
            )
    print(
        "| scenario | Mayer w_b unit | status | t_f [s] | \\|L_b(t_f)\\| / \\|L_t\\| | Eq. 6 | peak \\|tau\\| [N m] | "
        "re-sim grasp error at t_f | momentum drift [N m s] | min clearance [m] | solve step 1 + 2 | "
        "dv paper model: method / sync [m/s] | dv physical model: method / sync [m/s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(r)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
