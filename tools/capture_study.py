"""Through capture on both paper cases: the paper's method against the naive approach and the
synchronised approach's accounting (issue #25).

usage: .venv/bin/python tools/capture_study.py [--seed 0] [--rate 2] [--output out/capture_study] [--figure PNG]
For each paper scenario and approach (``method``, ``naive``): ``ff-planner simulate --engine
mujoco --through-capture`` without estimate errors (open loop) and with the ``default`` noise
model (tracking at ``--rate``), one seed: approach, grip, servo-lock, then the reaction wheels
(``CaptureSettings`` defaults). A third row per case, ``sync``, is the synchronised approach's
momentum accounting (``fuel.sync_stack_momentum``, not simulated). Writes ``summary.json``,
``summary.md`` (the table of docs/simulation.md, "Through capture", and whether servo locking
suffices per case) and ``stack_rate.png``: the base's rate after contact, and the momenta of
base, arm, target and wheels from the approach's start through the capture and the
stabilisation (noise-free runs). ``make capture-study`` runs it.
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
import numpy as np

from ff_planner.fuel import sync_stack_momentum
from ff_planner.momentum import momentum_to_balance
from ff_planner.paths import config_dir
from ff_planner.plan import json_safe
from ff_planner.sim import SimSettings, load_noise
from ff_planner.sim.capture import CaptureSettings
from ff_planner.sim.closed_loop import SimResult
from ff_planner.sim.study import AT_REST_DEG_S, ScenarioRig

SCENARIOS = {"paper_sc_target": "S/C", "paper_vega_rb": "Vega"}


def _row(case: str, approach: str, noise: str, r: SimResult) -> dict[str, Any]:
    c, p = r.capture, r.post_capture
    row: dict[str, Any] = {"case": case, "approach": approach, "noise": noise}
    row["contact"] = None if r.contact is None else dataclasses.asdict(r.contact)
    row["capture"] = None if c is None else dataclasses.asdict(c)
    row["post_capture"] = None if p is None else dataclasses.asdict(p)
    row["approach_series"] = {k: r.series[k] for k in ("t", "L_base_nms", "L_arm_nms", "L_target_nms") if k in r.series}
    return row


def _sync_row(case: str, rig: ScenarioRig, wheels: CaptureSettings) -> dict[str, Any]:
    """The synchronised approach's accounting (``ff_planner.fuel``) for the method's nominal
    capture geometry: the stack keeps |L_t| + I_c w_t + mu R^2 w_t and turns at w_t."""
    plan = rig.nominal
    dv = plan.delta_v
    w_t = float(np.linalg.norm(plan.target.state.angular_velocity))
    chaser = rig.service.chaser
    L_t = float(np.linalg.norm(momentum_to_balance(chaser, rig.request.q0, plan.target)))
    L = sync_stack_momentum(L_t, w_t, chaser.total_mass, plan.target.body.mass, dv.chaser_inertia_kgm2, dv.sync_radius_m)
    per_wheel = wheels.wheel_momentum_nms
    return {
        "case": case,
        "approach": "sync",
        "noise": "accounting",
        "momentum_to_absorb_nms": L,
        "stack_rate_deg_s": math.degrees(w_t),
        "wheel_time_s": L / wheels.wheel_torque_nm if L <= per_wheel else None,
        "wheels_saturate": L > per_wheel,
        "sync_radius_m": dv.sync_radius_m,
        "chaser_inertia_kgm2": dv.chaser_inertia_kgm2,
    }


def _fmt(x: float | None, spec: str = ".3g") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _markdown(rows: list[dict[str, Any]], wheels: CaptureSettings) -> str:
    head = (
        "| case | approach | noise | contact mm, mm/s | grip impulse N s, peak N | peak joint torque N m | base turns ° | joints settled s "
        "| L to absorb N m s | stack rate °/s (base) | wheels: time s, absorbed N m s | at rest after s |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for row in rows:
        name = SCENARIOS[row["case"]]
        if row["approach"] == "sync":
            wheel = f"≥ {_fmt(row['wheel_time_s'])}, {_fmt(row['momentum_to_absorb_nms'])}" if not row["wheels_saturate"] else "saturate"
            lines.append(
                f"| {name} | sync | accounting (fuel.py) | - | - | - | - | - | {_fmt(row['momentum_to_absorb_nms'])} | "
                f"{_fmt(row['stack_rate_deg_s'])} (the target's) | {wheel} | - |"
            )
            continue
        k = row["contact"] or {}
        contact = f"{1e3 * k.get('position_error_m', math.nan):.3g}, {1e3 * k.get('velocity_error_mps', math.nan):.2g}"
        c, p = row["capture"], row["post_capture"]
        if c is None or not c["success"] or p is None:
            why = "no contact" if c is None else f"capture failed: {c['reason']}"
            lines.append(f"| {name} | {row['approach']} | {row['noise']} | {contact} | {why} | | | | | | | |")
            continue
        limit = " (limit)" if p["joints_back_driven"] else ""
        a = p["attitude_control"]
        if a is None:
            wheel = "not needed"
        elif a["time_s"] is None:
            wheel = f"not at rest: {a['reason']}"
        else:
            wheel = f"{a['time_s']:.3g}, {a['absorbed_nms']:.3g}"
        lines.append(
            f"| {name} | {row['approach']} | {row['noise']} | {contact} | {c['impulse_ns']:.3g}, {c['peak_force_n']:.3g} | "
            f"{p['peak_joint_torque_nm']:.1f}{limit} | {p['base_attitude_excursion_deg']:.2g} | {p['joints_settled_s']:.2g} | "
            f"{p['momentum_to_absorb_nms']:.3g} | {p['stack_rate_deg_s']:.3g} ({p['base_rate_deg_s']:.3g}) | {wheel} | "
            f"{_fmt(p['stabilisation_time_s'])} |"
        )
    note = (
        f"\nWheels: {wheels.wheel_torque_nm:g} N m and {wheels.wheel_momentum_nms:g} N m s per base axis, from {wheels.lock_time_s:g} s "
        f"after contact, until the stack turns slower than {wheels.rest_rate_deg_s:g} °/s. `sync`: |L_t| + I_c w_t + mu R^2 w_t, "
        "not simulated; its wheel time is that over the torque limit (a lower bound).\n"
    )
    return head + "\n".join(lines) + "\n" + note + "\n" + _verdicts(rows) + "\n"


def _verdicts(rows: list[dict[str, Any]]) -> str:
    """Per case: does the paper's "servo locking suffices" hold for the method's runs?"""
    out = [f"Servo locking suffices (the method's stack turns slower than {AT_REST_DEG_S:g} °/s once its joints are locked, no attitude control):"]
    for row in rows:
        if row["approach"] != "method":
            continue
        c, p = row["capture"], row["post_capture"]
        name = f"{SCENARIOS[row['case']]}, noise {row['noise']}"
        if c is None or not c["success"] or p is None:
            out.append(f"- {name}: not decided: {'no contact' if c is None else 'the grip did not close: ' + c['reason']}")
            continue
        ok = p["stack_rate_deg_s"] <= AT_REST_DEG_S
        drives = "the drives within their limits"
        if p["joints_back_driven"]:
            drives = f"the drives at their {p['peak_joint_torque_nm']:.0f} N m limit (back-driven)"
        out.append(
            f"- {name}: {'yes' if ok else 'no'}: the stack at {p['stack_rate_deg_s']:.3g} °/s with {p['momentum_to_absorb_nms']:.3g} N m s left, "
            f"joints locked after {p['joints_settled_s']:.3g} s with {drives}, the base turned {p['base_attitude_excursion_deg']:.2g}°"
        )
    return "\n".join(out) + "\n"


def _figure(rows: list[dict[str, Any]], path: Path) -> None:
    fig, axes = plt.subplots(2, len(SCENARIOS), figsize=(13, 8.5))
    for col, case in enumerate(SCENARIOS):
        top, bottom = axes[0][col], axes[1][col]
        for row in rows:
            p = row.get("post_capture")
            if row["case"] != case or p is None:
                continue
            t = list(p["series"]["t"])
            rate = list(p["series"]["stack_rate_deg_s"])
            a = p["attitude_control"]
            if a is not None:
                t += [p["duration_s"] + x for x in a["series"]["t"]]
                rate += a["series"]["base_rate_deg_s"]
            top.plot(t, rate, label=f"{row['approach']}, noise {row['noise']}")
            if row["noise"] != "none":
                continue
            style = "-" if row["approach"] == "method" else "--"
            contact = row["contact"]["time_s"]
            ap = row["approach_series"]
            for part, colour in (("base", "C0"), ("arm", "C1"), ("target", "C2"), ("wheels", "C3")):
                ts, ls = [], []
                if part != "wheels" and f"L_{part}_nms" in ap:
                    ts += [x - contact for x in ap["t"]]
                    ls += ap[f"L_{part}_nms"]
                if part != "wheels":
                    ts += p["series"]["t"]
                    ls += p["series"][f"L_{part}_nms"]
                if a is not None:
                    ts += [p["duration_s"] + x for x in a["series"]["t"]]
                    ls += a["series"][f"L_{part}_nms"]
                if ts:
                    bottom.plot(ts, ls, style, color=colour, label=f"{part} ({row['approach']})")
        top.set_title(f"{SCENARIOS[case]}: the base's rate after contact (lock, then wheels)")
        top.set_ylabel("base angular rate [deg/s]")
        bottom.set_title(f"{SCENARIOS[case]}: angular momenta about the origin (noise-free)")
        bottom.set_ylabel("L along the spin axis [N m s]")
        for ax in (top, bottom):
            ax.set_xscale("symlog", linthresh=20.0)
            ax.set_xlabel("time from contact [s] (linear to 20 s, then logarithmic)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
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
    wheels = CaptureSettings()
    for case in SCENARIOS:
        rig = ScenarioRig(config_dir() / "scenarios" / f"{case}.yaml")
        wheels = rig.capture  # the scenario's capture section (the bundled ones: the defaults)
        for noise, rate in (("none", 0.0), ("default", args.rate)):
            for approach in ("method", "naive"):
                settings = SimSettings(tracking_rate_hz=rate, engine="mujoco", through_capture=True, approach=approach, capture=wheels)
                r = rig.run(load_noise(noise), settings, args.seed)
                rows.append(_row(case, approach, noise, r))
                print(f"[capture_study] {case} {approach} noise {noise}: {(r.capture.reason or 'gripped') if r.capture else r.failure}", flush=True)
        rows.append(_sync_row(case, rig, wheels))
    (out / "summary.json").write_text(json.dumps(json_safe({"seed": args.seed, "rate_hz": args.rate, "runs": rows}), indent=1) + "\n")
    (out / "summary.md").write_text(_markdown(rows, wheels))
    _figure(rows, out / "stack_rate.png")
    if args.figure:
        shutil.copyfile(out / "stack_rate.png", args.figure)
    print(f"[capture_study] wrote {out}/summary.md, summary.json, stack_rate.png in {time.monotonic() - begun:.0f} s")
    print(_markdown(rows, wheels))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
