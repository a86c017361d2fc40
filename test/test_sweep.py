"""Robustness sweeps (``ff_planner.sim.sweep``, ``ff-planner sweep``): the cases' draws, the
summary's numbers against the cases, the same summary on every backend (one process, two
processes, a local Ray instance), the figures and the CLI's refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ff_planner.cli import main as cli_main
from ff_planner.paths import config_dir
from ff_planner.sim import NOISE_MODELS, SimSettings
from ff_planner.sim.sweep import CaseOutcome, ProgressBar, draw_case, run_sweep, summarize_sweep

SC = config_dir() / "scenarios" / "paper_sc_target.yaml"
CASES = 3
SEED = 7


def test_a_case_depends_only_on_the_seed_and_its_index() -> None:
    model = NOISE_MODELS["default"]
    a, b = draw_case(model, 3, 5), draw_case(model, 3, 5)
    assert a == b
    assert draw_case(model, 3, 6) != a and draw_case(model, 4, 5) != a
    # the model's magnitudes are one standard deviation: over many cases the draws spread so
    many = [draw_case(model, 0, k).noise for k in range(2000)]
    att = np.array([n.initial_attitude_deg for n in many])
    spin = np.array([n.initial_spin_rate for n in many])
    assert att.min() >= 0 and np.sqrt(np.mean(att**2)) == pytest.approx(model.initial_attitude_deg, rel=0.05)
    assert np.std(spin) == pytest.approx(model.initial_spin_rate, rel=0.05) and spin.min() < 0 < spin.max()
    # the none model draws no errors at all
    assert draw_case(NOISE_MODELS["none"], 0, 1).noise.initial_position_m == 0.0


def _outcome(index: int, err: float | None, vel: float | None) -> CaseOutcome:
    return CaseOutcome(
        index, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, "solved" if err is not None else "infeasible",
        err is not None and err <= 0.01 and vel is not None and vel <= 0.01, err, vel, 0.0 if err is not None else None, 1, 1.0,
    )


def test_the_summary_counts_captures_against_the_bar_and_takes_statistics_over_contacts() -> None:
    outs = [_outcome(0, 0.002, 0.001), _outcome(1, 0.02, 0.001), _outcome(2, 0.003, 0.05), _outcome(3, None, None), _outcome(4, 0.004, 0.002)]
    s = summarize_sweep(outs, scenario="x", noise=NOISE_MODELS["default"], seed=0, settings=SimSettings(tracking_rate_hz=0.0))
    assert s["cases"] == 5 and s["captured"] == 2 and s["no_plan"] == 1
    assert s["success_rate"] == pytest.approx(0.4)
    assert s["grasp_error_m"]["median"] == pytest.approx(np.median([0.002, 0.02, 0.003, 0.004]))
    assert s["grasp_error_m"]["max"] == pytest.approx(0.02)
    assert s["grasp_error_m"]["p95"] == pytest.approx(np.percentile([0.002, 0.02, 0.003, 0.004], 95))
    assert s["grasp_velocity_error_mps"]["max"] == pytest.approx(0.05)
    assert [r["index"] for r in s["table"]] == [0, 1, 2, 3, 4] and "wall_s" not in s["table"][0]


def test_the_progress_bar_counts_and_writes_a_line_per_tenth_off_a_terminal(capsys) -> None:
    import io

    buf = io.StringIO()
    bar = ProgressBar(20, stream=buf)
    for k in range(20):
        bar.update(k % 2 == 0)
    lines = buf.getvalue().splitlines()
    assert len(lines) == 10 and lines[-1].startswith("[" + "#" * 30 + "] 20/20 cases, 10 captured")


@pytest.fixture(scope="module")
def local_two() -> list[CaseOutcome]:
    """The sweep on two local processes (each builds its rig and plans the truth once)."""
    return run_sweep(SC, CASES, NOISE_MODELS["default"], seed=SEED, workers=2)


def _summary(outcomes: list[CaseOutcome]) -> dict:
    return summarize_sweep(outcomes, scenario="paper_sc_target", noise=NOISE_MODELS["default"], seed=SEED, settings=SimSettings(tracking_rate_hz=0.0))


@pytest.mark.slow
def test_a_small_sweep_captures_and_its_numbers_are_the_cases(local_two) -> None:
    s = _summary(local_two)
    assert s["cases"] == CASES and [r["index"] for r in s["table"]] == list(range(CASES))
    # every case has a contact (the plan on its estimate solved), and a capture is exactly a
    # contact within the bar
    assert s["no_plan"] == 0
    for r in s["table"]:
        assert r["captured"] == (r["grasp_error_m"] <= 0.01 and r["grasp_velocity_error_mps"] <= 0.01)
    assert s["success_rate"] == sum(r["captured"] for r in s["table"]) / CASES
    errs = [r["grasp_error_m"] for r in s["table"] if r["grasp_error_m"] is not None]
    assert s["grasp_error_m"]["max"] == max(errs) and s["grasp_error_m"]["median"] == pytest.approx(np.median(errs))
    # each case's errors are its own draw: different first-estimate errors
    assert len({round(r["estimate_position_m"], 9) for r in s["table"]}) == CASES


@pytest.mark.slow
def test_a_local_ray_instance_with_one_actor_gives_the_summary_of_two_local_processes(local_two) -> None:
    """Neither the backend nor the number of workers changes a summary: each case draws from
    (seed, index) alone. (One Ray actor here against two processes keeps make test short; the
    200-case study compares two and two: ``make sweep-study``.)"""
    reference = json.dumps(_summary(local_two), sort_keys=True)
    ray = run_sweep(SC, CASES, NOISE_MODELS["default"], seed=SEED, workers=1, ray_address="local")
    assert json.dumps(_summary(ray), sort_keys=True) == reference


@pytest.mark.slow
def test_ff_planner_sweep_writes_the_summary_and_figures(tmp_path: Path, capsys) -> None:
    # without estimate errors every case captures: the planner's own error, open loop
    out = tmp_path / "sweep"
    rc = cli_main(["sweep", "--scenario", str(SC), "--cases", "2", "--seed", "1", "--workers", "1", "--noise", "none", "--output", str(out)])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["success_rate"] == 1.0 and s["grasp_error_m"]["max"] < 0.002
    for key in ("cases", "success_rate", "grasp_error_m", "grasp_velocity_error_mps", "table"):
        assert key in s
    assert set(s["grasp_error_m"]) == {"median", "p95", "max"} and s["cases"] == 2
    assert all(math.isfinite(s["grasp_error_m"][k]) for k in ("median", "p95", "max"))
    for png in ("errors.png", "success.png"):
        assert (out / png).stat().st_size > 10_000
    timings = json.loads((out / "timings.json").read_text())
    assert timings["backend"] == "local processes" and set(timings["case_wall_s"]) == {"0", "1"}
    err = capsys.readouterr()
    assert "2/2 cases" in err.err and "captured" in err.out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--cases", "0"], "--cases must be >= 1"),
        (["--cases", "2", "--seed", "-1"], "--seed must be >= 0"),
        (["--cases", "2", "--workers", "0"], "--workers must be >= 1"),
        (["--cases", "2", "--noise", "no_such_model"], "neither a built-in"),
        (["--cases", "2", "--tracking-rate-hz", "-1"], "tracking rate"),
    ],
)
def test_ff_planner_sweep_refuses_bad_arguments(tmp_path: Path, capsys, argv: list[str], needle: str) -> None:
    rc = cli_main(["sweep", "--scenario", str(SC), "--output", str(tmp_path / "o"), *argv])
    assert rc == 2
    assert needle in capsys.readouterr().err
