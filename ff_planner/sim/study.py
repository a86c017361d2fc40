"""Closed-loop runs of a scenario, set up once: the planning service, the request and the
nominal plan (the truth), then one ``simulate`` per (seed, tracking rate); and the summary
of many runs (median and worst contact errors, with and without tracking)."""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ff_planner.errors import RequestError, ScenarioError, SettingsError
from ff_planner.model import load_chaser
from ff_planner.plan import Plan
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.sim.capture import CaptureSettings
from ff_planner.sim.closed_loop import SimResult, SimSettings, simulate
from ff_planner.sim.noise import NoiseModel

__all__ = ["ScenarioRig", "summarize", "CONTACT_POSITION_OK_M", "CONTACT_VELOCITY_OK_MPS", "AT_REST_DEG_S"]

CONTACT_POSITION_OK_M = 0.01
CONTACT_VELOCITY_OK_MPS = 0.01
"""A contact within 1 cm and 1 cm/s counts as a capture (issue #10's bar)."""


class ScenarioRig:
    """A scenario ready for closed-loop runs.

    Raises FFPlannerError if the scenario's nominal plan (the truth) is not solved."""

    def __init__(self, scenario: str | Path, progress: Callable[[str], None] | None = None) -> None:
        sc = load_scenario(scenario)
        self.name = sc.name
        chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
        self.service = PlanningService(chaser, PlannerSettings(nodes=sc.problem.nodes, step1_nodes=sc.problem.step1_nodes), progress=None)
        self.request = request_from_scenario(sc, chaser)
        try:  # the scenario's ``capture`` section (the defaults where it is silent)
            given: dict[str, Any] = dict(sc.capture)
            self.capture = replace(CaptureSettings(), **given).checked()
        except SettingsError as exc:
            raise ScenarioError(sc.source, "capture", str(exc).removeprefix("capture: ")) from exc
        self.progress = progress
        self.nominal: Plan = self.service.plan(self.request, name=f"{sc.name} nominal")
        if not self.nominal.solved:
            raise RequestError(f"{sc.name}: the nominal plan (the truth of the simulation) is {self.nominal.status}: {self.nominal.status_text}")

    def run(self, noise: NoiseModel, settings: SimSettings, seed: int) -> SimResult:
        return simulate(self.service, self.request, self.nominal, noise, settings, seed, name=self.name, progress=self.progress)

    def run_both(self, noise: NoiseModel, settings: SimSettings, seed: int) -> tuple[SimResult, SimResult]:
        """(tracking at ``settings.tracking_rate_hz``, open loop) on the same seed."""
        return self.run(noise, settings, seed), self.run(noise, replace(settings, tracking_rate_hz=0.0), seed)


def _stats(values: Sequence[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "max": max(values), "min": min(values)}


def summarize(results: Sequence[SimResult]) -> dict[str, Any]:
    """Per (scenario, tracking rate): runs, captures (within 1 cm and 1 cm/s), and the median,
    worst and best contact errors; runs whose first plan failed are counted apart."""
    groups: dict[tuple[str, float], list[SimResult]] = {}
    for r in results:
        groups.setdefault((r.scenario, r.settings.tracking_rate_hz), []).append(r)
    rows = []
    for (scenario, rate), runs in sorted(groups.items()):
        done = [r for r in runs if r.contact is not None]
        row: dict[str, Any] = {
            "scenario": scenario,
            "tracking_rate_hz": rate,
            "runs": len(runs),
            "no_plan": len(runs) - len(done),
            "seeds": [r.seed for r in runs],
        }
        if done:
            pos = [r.contact.position_error_m for r in done if r.contact is not None]
            vel = [r.contact.velocity_error_mps for r in done if r.contact is not None]
            axis = [r.contact.axis_error_deg for r in done if r.contact is not None]
            row.update(
                captures=sum(p <= CONTACT_POSITION_OK_M and v <= CONTACT_VELOCITY_OK_MPS for p, v in zip(pos, vel, strict=True)),
                position_error_m=_stats(pos),
                velocity_error_mps=_stats(vel),
                axis_error_deg=_stats(axis),
                replans_used=_stats([sum(p.used for p in r.replans) for r in done]),
                replans_late=sum(sum(p.late for p in r.replans) for r in done),
                largest_join_jump_rad=max((p.join_jump_rad for r in done for p in r.replans if math.isfinite(p.join_jump_rad)), default=0.0),
                largest_join_jump_rad_s=max(
                    (p.join_jump_rad_s for r in done for p in r.replans if math.isfinite(p.join_jump_rad_s)), default=0.0
                ),
                plan_wall_s=_stats([p.wall_s for r in done for p in r.replans]),
            )
        through = [r for r in done if r.capture is not None]
        if through:
            row["post_capture"] = _post_capture_stats(through)
        rows.append(row)
    return {"schema": "ff_planner.sim_summary/1", "rows": rows}


AT_REST_DEG_S = 0.05
"""Issue #25's bar: a locked stack turning slower than this needs no attitude control, deg/s."""


def _post_capture_stats(runs: Sequence[SimResult]) -> dict[str, Any]:
    """Through capture (``SimSettings.through_capture``): how many grips closed, and over those
    the locked stack's figures (``PostCapture``) and the attitude control's."""
    gripped = [r.post_capture for r in runs if r.capture is not None and r.capture.success and r.post_capture is not None]
    out: dict[str, Any] = {"attempted": len(runs), "gripped": len(gripped)}
    if not gripped:
        return out
    wheels = [p.attitude_control for p in gripped if p.attitude_control is not None]
    rested = [p.stabilisation_time_s for p in gripped if p.stabilisation_time_s is not None]
    out.update(
        locking_suffices=sum(p.stack_rate_deg_s <= AT_REST_DEG_S for p in gripped),
        stack_rate_deg_s=_stats([p.stack_rate_deg_s for p in gripped]),
        momentum_to_absorb_nms=_stats([p.momentum_to_absorb_nms for p in gripped]),
        peak_joint_torque_nm=_stats([p.peak_joint_torque_nm for p in gripped]),
        base_attitude_excursion_deg=_stats([p.base_attitude_excursion_deg for p in gripped]),
        joints_settled_s=_stats([p.joints_settled_s for p in gripped]),
        impulse_ns=_stats([r.capture.impulse_ns for r in runs if r.capture is not None and r.capture.success]),
        at_rest=len(rested),
        stabilisation_time_s=_stats(rested) if rested else None,
        wheels_used=len(wheels),
        wheels_saturated=sum(a.saturated for a in wheels),
        momentum_drift_max=max(p.momentum_drift for p in gripped),
    )
    missed = [r.capture.position_error_m for r in runs if r.capture is not None and not r.capture.success]
    out["missed_by_m"] = _stats(missed) if missed else None
    return out


def markdown_post_capture(summary: dict[str, Any]) -> str:
    """The post-capture columns of the summary (rows that ran through capture), or ''."""
    rows = [r for r in summary["rows"] if "post_capture" in r]
    if not rows:
        return ""
    lines = [
        "| scenario | re-planning | grip closed | servo locking suffices (≤ 0.05 °/s) | stack rate after locking median / worst [°/s] | "
        "L to absorb median / worst [N m s] | peak joint torque worst [N m] | base turns median / worst [°] | joints locked median / worst [s] | "
        "at rest after median / worst [s] (wheels used, saturated) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        mode = f"tracking at {r['tracking_rate_hz']:g} Hz" if r["tracking_rate_hz"] > 0 else "open loop (one plan)"
        p = r["post_capture"]
        if not p["gripped"]:
            lines.append(f"| {r['scenario']} | {mode} | 0 of {p['attempted']} | | | | | | | |")
            continue
        rest = p["stabilisation_time_s"]
        rest_text = "-" if rest is None else f"{rest['median']:.3g} / {rest['max']:.3g}"
        lines.append(
            f"| {r['scenario']} | {mode} | {p['gripped']} of {p['attempted']} | {p['locking_suffices']} of {p['gripped']} | "
            f"{p['stack_rate_deg_s']['median']:.3g} / {p['stack_rate_deg_s']['max']:.3g} | "
            f"{p['momentum_to_absorb_nms']['median']:.3g} / {p['momentum_to_absorb_nms']['max']:.3g} | {p['peak_joint_torque_nm']['max']:.1f} | "
            f"{p['base_attitude_excursion_deg']['median']:.2g} / {p['base_attitude_excursion_deg']['max']:.2g} | "
            f"{p['joints_settled_s']['median']:.3g} / {p['joints_settled_s']['max']:.3g} | "
            f"{rest_text} ({p['wheels_used']}, {p['wheels_saturated']}); {p['at_rest']} at rest |"
        )
    return "\n".join(lines)


def markdown_summary(summary: dict[str, Any]) -> str:
    """The summary as the table the README quotes."""
    lines = [
        "| scenario | re-planning | runs | captures (1 cm, 1 cm/s) | position error median / worst [mm] | "
        "velocity error median / worst [mm/s] | axis error median / worst [deg] | plans used per run (median) | largest join jump [rad, rad/s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary["rows"]:
        mode = f"tracking at {r['tracking_rate_hz']:g} Hz" if r["tracking_rate_hz"] > 0 else "open loop (one plan)"
        if "position_error_m" not in r:
            lines.append(f"| {r['scenario']} | {mode} | {r['runs']} | no first plan in {r['no_plan']} | | | | | |")
            continue
        p, v, a = r["position_error_m"], r["velocity_error_mps"], r["axis_error_deg"]
        lines.append(
            f"| {r['scenario']} | {mode} | {r['runs']} | {r['captures']} of {r['runs'] - r['no_plan']}"
            + (f" ({r['no_plan']} without a first plan)" if r["no_plan"] else "")
            + f" | {1000 * p['median']:.1f} / {1000 * p['max']:.1f} | {1000 * v['median']:.1f} / {1000 * v['max']:.1f} | "
            f"{a['median']:.2f} / {a['max']:.2f} | {r['replans_used']['median']:.0f} | "
            f"{r['largest_join_jump_rad']:.1e}, {r['largest_join_jump_rad_s']:.1e} |"
        )
    return "\n".join(lines)


def write_summary(summary: dict[str, Any], folder: Path) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    js = folder / "summary.json"
    md = folder / "summary.md"
    js.write_text(json.dumps(summary, indent=1) + "\n")
    post = markdown_post_capture(summary)
    md.write_text(markdown_summary(summary) + "\n" + (f"\nThrough capture (MuJoCo):\n\n{post}\n" if post else ""))
    return js, md
