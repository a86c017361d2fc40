"""Robustness sweeps: many captures of one scenario, each on its own drawn estimate errors
(``ff-planner sweep``).

Case k of a sweep with seed s (k = 0 .. cases - 1) draws, from ``numpy.random.default_rng
((s, k))`` alone (so a case's numbers depend on nothing but s and k: not on the worker, the
order or the cluster that runs it):

  * the estimate's error magnitudes, with the noise model's values as one standard
    deviation: centre-of-mass position, attitude and grasp-point offsets |N(0, 1)| times
    ``initial_position_m``, ``initial_attitude_deg``, ``initial_grasp_point_m``; the spin-rate
    error N(0, 1) times ``initial_spin_rate`` (relative, signed); the chaser base's inertia
    error N(0, 1) times ``base_inertia_error`` (clipped to the model's [-0.5, 0.5]); the white
    noise as in the model;
  * the seed of its simulation (directions of the errors, the white noise).

The case then runs ``ff_planner.sim.closed_loop.simulate``: the plan is made on the estimate
(the first one, with the tracking rate 0 of the default: open loop; re-planning otherwise),
executed by the tracking controller on the Pinocchio plant, and the grasp frame is compared
with the true grasp feature at contact. A capture is a contact within 1 cm and 1 cm/s
(``CONTACT_POSITION_OK_M``, ``CONTACT_VELOCITY_OK_MPS``); a case whose plan failed is not a
capture and has no contact errors.

The cases run on local processes (``workers``; each builds the scenario once: the service and
the nominal plan, which is the truth) or on Ray actors (``ray_address``: a cluster's address,
or ``"local"`` for a Ray instance started on this machine). The summary depends only on the
cases' results, sorted by case, so the same seed gives the same summary either way; wall
times go to ``timings.json``, not into the summary.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from ff_planner.errors import EnvironmentFailure, SettingsError
from ff_planner.plan import json_safe
from ff_planner.sim.closed_loop import SimSettings
from ff_planner.sim.noise import NoiseModel
from ff_planner.sim.study import CONTACT_POSITION_OK_M, CONTACT_VELOCITY_OK_MPS

__all__ = [
    "SweepCase",
    "CaseOutcome",
    "draw_case",
    "run_sweep",
    "summarize_sweep",
    "write_sweep",
    "SUMMARY_SCHEMA",
    "ProgressBar",
]

SUMMARY_SCHEMA = "ff_planner.sweep_summary/1"


@dataclass(frozen=True)
class SweepCase:
    """One case: its index, the noise model it draws and its simulation seed."""

    index: int
    noise: NoiseModel
    sim_seed: int


def draw_case(model: NoiseModel, seed: int, index: int) -> SweepCase:
    """Case ``index`` of a sweep with ``seed`` (the module text)."""
    rng = np.random.default_rng((int(seed), int(index)))
    z = rng.normal(size=5)
    noise = dataclasses.replace(
        model,
        name=f"{model.name} case {index}",
        initial_position_m=model.initial_position_m * abs(float(z[0])),
        initial_attitude_deg=model.initial_attitude_deg * abs(float(z[1])),
        initial_grasp_point_m=model.initial_grasp_point_m * abs(float(z[2])),
        initial_spin_rate=float(np.clip(model.initial_spin_rate * z[3], -0.5, 0.5)),
        base_inertia_error=float(np.clip(model.base_inertia_error * z[4], -0.5, 0.5)),
    )
    return SweepCase(index, noise, int(rng.integers(0, 2**31 - 1)))


@dataclass(frozen=True)
class CaseOutcome:
    """What one case gave: the drawn errors, the first estimate's errors and the contact."""

    index: int
    sim_seed: int
    initial_position_m: float
    initial_attitude_deg: float
    initial_grasp_point_m: float
    initial_spin_rate: float
    base_inertia_error: float
    estimate_position_m: float
    """The first estimate's errors (the one the first plan is made on): position, m."""
    estimate_attitude_deg: float
    estimate_spin_rate_deg_s: float
    plan_status: str
    captured: bool
    grasp_error_m: float | None
    grasp_velocity_error_mps: float | None
    axis_error_deg: float | None
    plans_used: int
    wall_s: float
    """Wall time of the case (not part of the summary)."""

    def row(self) -> dict[str, Any]:
        """The case's row in the summary (everything but its wall time)."""
        d = dataclasses.asdict(self)
        d.pop("wall_s")
        return d


def run_case(rig: Any, case: SweepCase, settings: SimSettings) -> CaseOutcome:
    """Run ``case`` on a ``ScenarioRig``."""
    t0 = time.perf_counter()
    result = rig.run(case.noise, settings, case.sim_seed)
    wall = time.perf_counter() - t0
    est = result.estimates[0] if result.estimates else None
    c = result.contact
    first = result.replans[0].status if result.replans else "no plan"
    return CaseOutcome(
        index=case.index,
        sim_seed=case.sim_seed,
        initial_position_m=case.noise.initial_position_m,
        initial_attitude_deg=case.noise.initial_attitude_deg,
        initial_grasp_point_m=case.noise.initial_grasp_point_m,
        initial_spin_rate=case.noise.initial_spin_rate,
        base_inertia_error=case.noise.base_inertia_error,
        estimate_position_m=est.position_m if est else math.nan,
        estimate_attitude_deg=est.attitude_deg if est else math.nan,
        estimate_spin_rate_deg_s=est.spin_rate_deg_s if est else math.nan,
        plan_status=first,
        captured=c is not None and c.position_error_m <= CONTACT_POSITION_OK_M and c.velocity_error_mps <= CONTACT_VELOCITY_OK_MPS,
        grasp_error_m=None if c is None else c.position_error_m,
        grasp_velocity_error_mps=None if c is None else c.velocity_error_mps,
        axis_error_deg=None if c is None else c.axis_error_deg,
        plans_used=sum(p.used for p in result.replans),
        wall_s=wall,
    )


# -- the workers --------------------------------------------------------------------------------
_RIG: Any = None
_SETTINGS: SimSettings | None = None


def _init_worker(scenario: str, settings: SimSettings) -> None:
    """A local worker process: build the scenario's rig once (service, nominal plan)."""
    global _RIG, _SETTINGS
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from ff_planner.sim.study import ScenarioRig

    _RIG = ScenarioRig(scenario)
    _SETTINGS = settings


def _run_in_worker(case: SweepCase) -> CaseOutcome:
    assert _RIG is not None and _SETTINGS is not None
    return run_case(_RIG, case, _SETTINGS)


def _run_local(scenario: str, cases: Sequence[SweepCase], settings: SimSettings, workers: int) -> Iterator[CaseOutcome]:
    if workers == 1:
        from ff_planner.sim.study import ScenarioRig

        rig = ScenarioRig(scenario)
        for case in cases:
            yield run_case(rig, case, settings)
        return
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_init_worker, initargs=(scenario, settings)) as pool:
        futures = [pool.submit(_run_in_worker, case) for case in cases]
        for f in as_completed(futures):
            yield f.result()


def _run_ray(scenario: str, cases: Sequence[SweepCase], settings: SimSettings, workers: int, address: str) -> Iterator[CaseOutcome]:
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - ray is in the lock
        raise EnvironmentFailure(f"--ray needs the ray package (pip install ray): {exc}") from exc
    started = not ray.is_initialized()
    if started:
        source = str(Path(__file__).resolve().parents[2])
        env = {"env_vars": {"OMP_NUM_THREADS": "1", "PYTHONPATH": os.pathsep.join([source, os.environ.get("PYTHONPATH", "")])}}
        try:
            if address == "local":
                ray.init(num_cpus=workers, include_dashboard=False, runtime_env=env, log_to_driver=False)
            else:
                ray.init(address=address, runtime_env=env, log_to_driver=False)
        except Exception as exc:
            raise EnvironmentFailure(f"cannot connect to the Ray cluster at {address!r}: {exc}") from exc
    try:

        @ray.remote(num_cpus=1)
        class SweepWorker:
            def __init__(self, scenario: str, settings: SimSettings) -> None:
                _init_worker(scenario, settings)

            def run(self, case: SweepCase) -> CaseOutcome:
                return _run_in_worker(case)

        n = max(1, min(workers, len(cases)))
        actors = [SweepWorker.remote(scenario, settings) for _ in range(n)]  # type: ignore[attr-defined]
        pending = {}
        queue = list(cases)
        for actor in actors:
            if queue:
                pending[actor.run.remote(queue.pop(0))] = actor
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            ref = done[0]
            actor = pending.pop(ref)
            try:
                yield ray.get(ref)
            except ray.exceptions.RayError as exc:
                raise EnvironmentFailure(f"a Ray worker failed: {exc}") from exc
            if queue:
                pending[actor.run.remote(queue.pop(0))] = actor
    finally:
        if started:
            ray.shutdown()


# -- progress -----------------------------------------------------------------------------------
class ProgressBar:
    """A progress bar on a stream: redrawn in place on a terminal, else one line per 10 %."""

    def __init__(self, total: int, stream: Any = None, width: int = 30) -> None:
        self.total, self.width = total, width
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done = 0
        self.captured = 0
        self.t0 = time.perf_counter()
        self._last_decile = 0

    def update_with(self, outcome: CaseOutcome) -> None:
        """``update`` from a case's outcome (for ``run_sweep``'s ``on_case``)."""
        self.update(outcome.captured)

    def update(self, captured: bool) -> None:
        self.done += 1
        self.captured += bool(captured)
        frac = self.done / max(1, self.total)
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / self.done * (self.total - self.done)
        filled = int(round(self.width * frac))
        line = (
            f"[{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} cases, "
            f"{self.captured} captured, {elapsed:.0f} s, ETA {eta:.0f} s"
        )
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.done == self.total else ""))
            self.stream.flush()
        elif int(10 * frac) > self._last_decile or self.done == self.total:
            self._last_decile = int(10 * frac)
            self.stream.write(line + "\n")
            self.stream.flush()


# -- the sweep ----------------------------------------------------------------------------------
def run_sweep(
    scenario: str | Path,
    cases: int,
    noise: NoiseModel,
    *,
    seed: int = 0,
    settings: SimSettings | None = None,
    workers: int | None = None,
    ray_address: str | None = None,
    on_case: Callable[[CaseOutcome], None] | None = None,
) -> list[CaseOutcome]:
    """Run ``cases`` cases of ``scenario`` (the module text), sorted by case index.

    Args:
        workers: local processes, or Ray actors (default: the machine's cores, at most the cases).
        ray_address: None for local processes; a Ray address, or ``"local"``.
        on_case: told each outcome as it arrives (a progress bar).
    """
    if not 1 <= cases <= 100_000:
        raise SettingsError(f"cases must be in [1, 100000], got {cases}")
    if seed < 0:
        raise SettingsError(f"seed must be >= 0, got {seed}")
    settings = (settings or SimSettings(tracking_rate_hz=0.0)).checked()
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise SettingsError(f"workers must be >= 1, got {n}")
    n = min(n, cases)
    drawn = [draw_case(noise, seed, k) for k in range(cases)]
    path = str(Path(scenario).resolve()) if Path(scenario).exists() else str(scenario)
    runner = _run_ray(path, drawn, settings, n, ray_address) if ray_address else _run_local(path, drawn, settings, n)
    out: list[CaseOutcome] = []
    for outcome in runner:
        out.append(outcome)
        if on_case is not None:
            on_case(outcome)
    return sorted(out, key=lambda o: o.index)


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p95": None, "max": None}
    a = np.asarray(values, dtype=float)
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def summarize_sweep(
    outcomes: Sequence[CaseOutcome], *, scenario: str, noise: NoiseModel, seed: int, settings: SimSettings
) -> dict[str, Any]:
    """The summary: cases, success rate (captures / cases), the contact errors' median, 95th
    percentile and maximum over the cases with a contact, and the per-case table."""
    contacts = [o for o in outcomes if o.grasp_error_m is not None]
    return {
        "schema": SUMMARY_SCHEMA,
        "scenario": scenario,
        "noise": noise.to_dict(),
        "seed": seed,
        "tracking_rate_hz": settings.tracking_rate_hz,
        "latency_s": settings.latency_s,
        "capture_bar": {"position_m": CONTACT_POSITION_OK_M, "velocity_mps": CONTACT_VELOCITY_OK_MPS},
        "cases": len(outcomes),
        "captured": sum(o.captured for o in outcomes),
        "no_plan": len(outcomes) - len(contacts),
        "success_rate": sum(o.captured for o in outcomes) / max(1, len(outcomes)),
        "grasp_error_m": _stats([o.grasp_error_m for o in contacts if o.grasp_error_m is not None]),
        "grasp_velocity_error_mps": _stats([o.grasp_velocity_error_mps for o in contacts if o.grasp_velocity_error_mps is not None]),
        "axis_error_deg": _stats([o.axis_error_deg for o in contacts if o.axis_error_deg is not None]),
        "table": [o.row() for o in outcomes],
    }


def write_sweep(summary: dict[str, Any], outcomes: Sequence[CaseOutcome], folder: str | Path, *, backend: str) -> list[Path]:
    """Write ``summary.json``, ``timings.json`` (wall times, the backend) and the figures
    (``errors.png``, ``success.png``) into ``folder``."""
    from ff_planner.sim.plots import plot_sweep

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    js = out / "summary.json"
    js.write_text(json.dumps(json_safe(summary), indent=1) + "\n")
    walls = [o.wall_s for o in outcomes]
    timings = out / "timings.json"
    timings.write_text(
        json.dumps({"backend": backend, "case_wall_s": {str(o.index): o.wall_s for o in outcomes}, "total_case_wall_s": float(sum(walls))}, indent=1)
        + "\n"
    )
    return [js, timings, *plot_sweep(summary, out)]
