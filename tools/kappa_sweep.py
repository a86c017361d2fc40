"""|L_b(t_f)| / |L_t| over the Mayer weight kappa_1 in SI units, for both paper targets.

usage: .venv/bin/python tools/kappa_sweep.py [--out DIR] [--figure PNG]
The Mayer term is kappa_1 |w_b(t_f)| with |w_b| in rad/s (``mayer_omega_unit: rad/s``);
the scenarios' reading of the paper (kappa_1 = 1 with |w_b| in deg/s) is kappa_1 = 180/pi =
57.3 here. Plans each (target, kappa_1) with the default pipeline, keeps kappa_2 and kappa_3
at the paper's values, and writes DIR/kappa1.json, the figure (default
docs/figures/kappa1.png) and a markdown table on stdout.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import math
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService

KAPPA1_SI = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 180.0 / math.pi, 100.0, 300.0, 1000.0)
TARGETS = ("paper_sc_target", "paper_vega_rb")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/kappa1")
    ap.add_argument("--figure", default="docs/figures/kappa1.png")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict[str, float | str]]] = {}
    service = None
    for name in TARGETS:
        sc = load_scenario(config_dir() / "scenarios" / f"{name}.yaml")
        if service is None:
            chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
            service = PlanningService(chaser, PlannerSettings(nodes=sc.problem.nodes, step1_nodes=sc.problem.step1_nodes))
        base = request_from_scenario(sc, service.chaser)
        rows = results[name] = []
        for k1 in KAPPA1_SI:
            request = dc.replace(base, mayer_omega_unit="rad/s", kappa=(k1, base.kappa[1], base.kappa[2]))
            plan = service.plan(request, name=f"{name} k1={k1:g}")
            rows.append(
                {
                    "kappa1_si": k1,
                    "status": str(plan.status),
                    "tf_s": plan.tf,
                    "L_b_tf_ratio": plan.summary.L_b_tf_ratio,
                    "verified": plan.verification.passed,
                }
            )
    (out / "kappa1.json").write_text(json.dumps(results, indent=2))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, rows in results.items():
        solved = [r for r in rows if r["status"] == "solved"]
        ax.semilogx([r["kappa1_si"] for r in solved], [100 * float(r["L_b_tf_ratio"]) for r in solved], "o-", label=name)
    ax.axvline(180.0 / math.pi, color="grey", ls="--", lw=0.8)
    ax.text(180.0 / math.pi * 1.08, ax.get_ylim()[1] * 0.9, "57.3: kappa_1 = 1 per deg/s", fontsize=8, color="grey")
    ax.set_xlabel("kappa_1 (Mayer weight on |w_b(t_f)| in rad/s)")
    ax.set_ylabel("|L_b(t_f)| / |L_t| [%]")
    ax.set_title("Momentum left in the base at contact over kappa_1 (kappa_2 = 0.02, kappa_3 = 0.001)")
    ax.title.set_fontsize(9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend()
    fig.tight_layout()
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=120)
    print("| kappa_1 (rad/s) | " + " | ".join(f"{n}: t_f [s], \\|L_b(t_f)\\|/\\|L_t\\|" for n in TARGETS) + " |")
    print("|---|" + "---|" * len(TARGETS))
    for i, k1 in enumerate(KAPPA1_SI):
        cells = []
        for name in TARGETS:
            r = results[name][i]
            cells.append(f"{r['tf_s']:.2f}, {100 * float(r['L_b_tf_ratio']):.2f} %" + ("" if r["status"] == "solved" else f" ({r['status']})"))
        print(f"| {k1:.3g} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
