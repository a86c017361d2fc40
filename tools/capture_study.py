"""Through capture on both paper cases: the paper's method against the naive approach (issue #25).

usage: .venv/bin/python tools/capture_study.py [--seed 0] [--rate 2] [--output out/capture_study] [--figure PNG]
For each paper scenario and approach (``method``, ``naive``): ``ff-planner simulate --engine
mujoco --through-capture`` without estimate errors (open loop) and with the ``default`` noise
model (tracking at ``--rate``), one seed. Writes ``summary.json``, ``summary.md`` (the table of
docs/simulation.md, "Through capture") and ``stack_rate.png``: the base's angular rate after
contact, while the joints lock, for every run whose grip closed. ``make capture-study`` runs it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shutil
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ff_planner.paths import config_dir
from ff_planner.plan import json_safe
from ff_planner.sim import SimSettings, load_noise
from ff_planner.sim.closed_loop import SimResult
from ff_planner.sim.study import ScenarioRig

SCENARIOS = {"paper_sc_target": "S/C", "paper_vega_rb": "Vega"}


def _row(case: str, approach: str, noise: str, r: SimResult) -> dict[str, Any]:
    c, p = r.capture, r.post_capture
    row: dict[str, Any] = {"case": case, "approach": approach, "noise": noise}
    row["contact"] = None if r.contact is None else dataclasses.asdict(r.contact)
    row["capture"] = None if c is None else dataclasses.asdict(c)
    row["post_capture"] = None if p is None else dataclasses.asdict(p)
    return row


def _markdown(rows: list[dict[str, Any]]) -> str:
    head = (
        "| case | approach | noise | contact mm, mm/s | grip impulse N s, peak N | peak joint torque N m | base turns ° | settled after s "
        "| L to absorb N m s | stack rate °/s (base at the end) |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for row in rows:
        k = row["contact"] or {}
        contact = f"{1e3 * k.get('position_error_m', math.nan):.3g}, {1e3 * k.get('velocity_error_mps', math.nan):.2g}"
        c, p = row["capture"], row["post_capture"]
        if c is None or not c["success"] or p is None:
            why = "no contact" if c is None else f"capture failed: {c['reason']}"
            lines.append(f"| {SCENARIOS[row['case']]} | {row['approach']} | {row['noise']} | {contact} | {why} | | | | | |")
            continue
        limit = " (limit)" if p["joints_back_driven"] else ""
        lines.append(
            f"| {SCENARIOS[row['case']]} | {row['approach']} | {row['noise']} | {contact} | {c['impulse_ns']:.3g}, {c['peak_force_n']:.3g} | "
            f"{p['peak_joint_torque_nm']:.1f}{limit} | {p['base_attitude_excursion_deg']:.2g} | {p['stabilisation_time_s']:.2g} | "
            f"{p['momentum_to_absorb_nms']:.3g} | {p['stack_rate_deg_s']:.3g} ({p['base_rate_deg_s']:.3g}) |"
        )
    return head + "\n".join(lines) + "\n"


def _figure(rows: list[dict[str, Any]], path: Path) -> None:
    fig, axes = plt.subplots(1, len(SCENARIOS), figsize=(12, 4.5), sharey=True)
    for ax, case in zip(axes, SCENARIOS, strict=True):
        for row in rows:
            p = row["post_capture"]
            if row["case"] != case or p is None:
                continue
            s = p["series"]
            ax.plot(s["t"], s["stack_rate_deg_s"], label=f"{row['approach']}, noise {row['noise']}: {p['stack_rate_deg_s']:.3g} deg/s as one body")
        ax.set_title(f"{SCENARIOS[case]}: the base's rate while the joints lock")
        ax.set_xlabel("time after contact [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("base angular rate [deg/s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rate", type=float, default=2.0, help="re-planning rate of the runs with estimate errors, Hz")
    ap.add_argument("--output", default="out/capture_study")
    ap.add_argument("--figure", help="also copy stack_rate.png here (e.g. docs/figures/capture_stack_rate.png)")
    args = ap.parse_args()
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    begun = time.monotonic()
    for case in SCENARIOS:
        rig = ScenarioRig(config_dir() / "scenarios" / f"{case}.yaml")
        for noise, rate in (("none", 0.0), ("default", args.rate)):
            for approach in ("method", "naive"):
                settings = SimSettings(tracking_rate_hz=rate, engine="mujoco", through_capture=True, approach=approach)
                r = rig.run(load_noise(noise), settings, args.seed)
                rows.append(_row(case, approach, noise, r))
                print(f"[capture_study] {case} {approach} noise {noise}: {(r.capture.reason or 'gripped') if r.capture else r.failure}", flush=True)
    (out / "summary.json").write_text(json.dumps(json_safe({"seed": args.seed, "rate_hz": args.rate, "runs": rows}), indent=1) + "\n")
    (out / "summary.md").write_text(_markdown(rows))
    _figure(rows, out / "stack_rate.png")
    if args.figure:
        shutil.copyfile(out / "stack_rate.png", args.figure)
    print(f"[capture_study] wrote {out}/summary.md, summary.json, stack_rate.png in {time.monotonic() - begun:.0f} s")
    print(_markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
