#!/usr/bin/env python3
"""Capture windows on made-up planar captures (issue #22): how often a window is found, and
how long an answer takes after the screen, solved or not.

Each seed draws a target the repository does not bundle, seen by the paper's planar chaser
(config/urdf/chaser_planar.urdf, pre-loaded by Eq. 12 at the state time): a box of side
1.2-2.2 m and 400-1000 kg (uniform density), spinning about z at +-2 to +-6 deg/s, its grasp
point 0.3-0.8 m out from a face along -y body, approach along +y body; its centre of mass
4.2-5.8 m from the chaser's, 60-120 deg from the chaser's x axis; its yaw uniform; the arm at
the paper's Eq. 13 angles +-15 deg per joint. ``PlanningService.plan_window`` searches a
120 s window from the state time (offline: no clock). Reported per seed: the answer, the
start, the screen's time, the reach checks' time, the IPOPT attempts' time, the wall time.

    .venv/bin/python tools/window_study.py --seeds 12 --output out/bench/window_study.md
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

from ff_planner.chaser_state import ChaserState, rewind
from ff_planner.model import Chaser, load_chaser
from ff_planner.momentum import momentum_to_balance, preload_base_velocity
from ff_planner.paths import config_dir
from ff_planner.request import CaptureRequest
from ff_planner.scenario import parse_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.window import window_horizon_s

EQ13_DEG = (-60.0, 45.0, 45.0, -30.0)


def made_up_scenario(seed: int) -> dict:
    """The scenario dictionary of seed ``seed`` (see the module text)."""
    rng = np.random.default_rng(seed)
    side = rng.uniform(1.2, 2.2)
    mass = rng.uniform(400.0, 1000.0)
    inertia = mass * side**2 / 6.0
    rate = rng.uniform(2.0, 6.0) * rng.choice([-1.0, 1.0])
    reach_out = side / 2 + rng.uniform(0.3, 0.8)
    distance, bearing = rng.uniform(4.2, 5.8), math.radians(rng.uniform(60.0, 120.0))
    yaw = rng.uniform(-math.pi, math.pi)
    arm = [a + rng.uniform(-15.0, 15.0) for a in EQ13_DEG]
    return {
        "name": f"made_up_{seed}",
        "description": f"made-up box {side:.2f} m, {mass:.0f} kg, {rate:+.2f} deg/s, grasp {reach_out:.2f} m out",
        "chaser": {
            "urdf": str(config_dir() / "urdf" / "chaser_planar.urdf"),
            "root_joint": "planar",
            "grasp_frame": "grasp_tool",
            "base_position": [0.0, 0.0, 0.0],
            "base_orientation": [0.0, 0.0, 0.0, 1.0],
            "q_arm0_deg": arm,
        },
        "target": {
            "mass": mass,
            "inertia": [[inertia, 0.0, 0.0], [0.0, inertia, 0.0], [0.0, 0.0, inertia]],
            "shape": "box",
            "size": [side, side, side],
            "state_time": "t0",
            "com_position": [distance * math.cos(bearing), distance * math.sin(bearing), 0.0],
            "orientation": [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)],
            "angular_velocity_deg_s": [0.0, 0.0, rate],
            "com_velocity": [0.0, 0.0, 0.0],
            "grasp_point_body": [0.0, -reach_out, 0.0],
            "approach_axis_body": [0.0, 1.0, 0.0],
        },
        "problem": {
            "tf_min_s": 1.0,
            "tf_max_s": 60.0,
            "nodes": 30,
            "step1_nodes": 20,
            "kappa": [1.0, 0.02, 0.001],
            "collision_margin_m": 0.05,
            "momentum_condition": "eq6",
            "mayer_omega_unit": "deg/s",
        },
    }


PAPER_TF_S = 7.199
"""The paper's S/C optimum: its contact pose is this long after its start."""


def paper_like_request(seed: int, chaser: Chaser) -> tuple[CaptureRequest, str]:
    """The paper's S/C capture perturbed (mass and inertia x0.7-1.3, spin -3 to -7 deg/s,
    grasp point 1.3-1.9 m out, centre of mass +-0.4 m and +-8 deg of bearing from the
    paper's), its start geometry (the target yawed back by its rate x 7.199 s, the arm at
    Eq. 13, the chaser pre-loaded) described D s earlier, D uniform in [0, 120): target
    retimed by -D, chaser rewound by D (``chaser_state.rewind``)."""
    rng = np.random.default_rng(1000 + seed)
    scale = rng.uniform(0.7, 1.3)
    rate = -rng.uniform(3.0, 7.0)
    reach_out = rng.uniform(1.3, 1.9)
    r0 = math.hypot(0.3149, 5.2615) + rng.uniform(-0.4, 0.4)
    bearing = math.atan2(5.2615, 0.3149) + math.radians(rng.uniform(-8.0, 8.0))
    D = float(rng.uniform(0.0, 120.0))
    yaw = -math.radians(rate) * PAPER_TF_S  # back from the contact pose (yaw 0) to the start
    data = made_up_scenario(0)
    data["chaser"]["q_arm0_deg"] = list(EQ13_DEG)
    inertia = 579.28 * scale
    data["target"].update(
        mass=868.92 * scale,
        inertia=[[inertia, 0.0, 0.0], [0.0, inertia, 0.0], [0.0, 0.0, inertia]],
        size=[2.0, 2.0, 2.0],
        com_position=[r0 * math.cos(bearing), r0 * math.sin(bearing), 0.0],
        orientation=[0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)],
        angular_velocity_deg_s=[0.0, 0.0, rate],
        grasp_point_body=[0.0, -reach_out, 0.0],
    )
    request = request_from_scenario(parse_scenario(data, f"paper-like seed {seed}"), chaser)
    v_pre = preload_base_velocity(chaser, request.q0, momentum_to_balance(chaser, request.q0, request.target_motion))
    back = rewind(chaser, ChaserState(0.0, request.q0, v_pre), D)
    earlier = dataclasses.replace(request, target_state=request.target_motion.retimed(-D).state, q0=back.q, v0=None)
    text = f"paper-like x{scale:.2f}, {rate:+.2f} deg/s, grasp {reach_out:.2f} m out, {r0:.2f} m away, D = {D:.1f} s"
    return earlier, text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=12, help="made-up captures, seeds 0..N-1")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--window-s", type=float, default=120.0)
    ap.add_argument("--family", choices=("random", "paper_like"), default="paper_like", help="made-up geometries, or the paper's perturbed")
    ap.add_argument("--method", choices=("chebyshev_lobatto", "shooting"), default="chebyshev_lobatto", help="step 2's method")
    ap.add_argument("--output", type=Path, default=Path("out/bench/window_study.md"))
    args = ap.parse_args(argv)
    chaser = load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool")
    if args.method == "shooting":
        settings = PlannerSettings(method="shooting", nodes=21, step1_nodes=20, clearance_rows="smooth_min")
    else:
        settings = PlannerSettings(nodes=30, step1_nodes=20)
    service = PlanningService(chaser, settings)
    service.warm_up()
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        if args.family == "random":
            data = made_up_scenario(seed)
            request: CaptureRequest = request_from_scenario(parse_scenario(data, f"seed {seed}"), chaser)
            text = data["description"]
        else:
            request, text = paper_like_request(seed, chaser)
        begun = time.monotonic()
        plan = service.plan_window(request, horizon_s=window_horizon_s(request, args.window_s), name=f"{args.family}_{seed}")
        wall = time.monotonic() - begun
        w = plan.window or {}
        checks = sum(c["duration_s"] for c in w.get("reach_checks", []))
        attempts = w.get("attempts", [])
        solving = sum(a["duration_s"] for a in attempts)
        row = (
            seed,
            text,
            str(plan.status),
            f"{plan.start_offset_s:.1f}" if plan.solved else "-",
            f"{plan.tf:.2f}" if plan.solved else "-",
            f"{w.get('screen_s', math.nan):.2f}",
            f"{len(w.get('reach_checks', []))} / {checks:.2f}",
            f"{len(attempts)} / {solving:.1f}",
            f"{wall - w.get('screen_s', 0.0):.1f}",
        )
        rows.append(row)
        print(" | ".join(str(x) for x in row), flush=True)
    head = ["seed", "capture", "answer", "start s", "t_f s", "screen s", "reach checks n / s", "attempts n / s", "after screen s"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
    args.output.parent.mkdir(parents=True, exist_ok=True)
    title = f"# Capture windows on made-up captures (tools/window_study.py --family {args.family} --method {args.method})"
    args.output.write_text(title + "\n\n" + "\n".join(lines) + "\n")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
