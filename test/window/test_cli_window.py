"""ff-planner plan --window-s: the paper start found from an earlier instant, a target never in reach, refusals."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from window_cases import (
    FAR_OFFSET_M,
    SCENARIO,
    _t0_scenario,
    _target_mismatch,
)

from ff_planner.cli import main as cli_main
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.window import VERDICT_ITERATIONS


@pytest.mark.slow
def test_cli_window_finds_the_start(tmp_path: Path, chaser, paper_request, motion0, capsys) -> None:
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 40.0, "d40")
    # the file is the case it means to be: arm at Eq. 13, the target 40 s before the paper's start
    req = request_from_scenario(load_scenario(f), chaser)
    assert np.degrees(req.q0[4:]) == pytest.approx([-60.0, 45.0, 45.0, -30.0], abs=1e-9)
    assert _target_mismatch(req.target_motion.retimed(40.0), motion0, 0.0)[0] <= 1e-9
    out = tmp_path / "plan.json"
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(out), "--window-s", "120", "--quiet"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    data = json.loads(out.read_text())
    assert data["status"] == "solved"
    assert data["start_offset_s"] == pytest.approx(40.0, abs=0.5)
    assert data["window"]["horizon_s"] == pytest.approx(120.0, abs=1e-9)  # the chaser turns: the whole window
    assert re.search(r"start\s+: (\d+\.\d\d) s after the scenario's state time", printed)


def test_cli_window_target_never_in_reach(tmp_path: Path, chaser, paper_request, motion0, capsys) -> None:
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 40.0, "far", FAR_OFFSET_M)
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(tmp_path / "p.json"), "--window-s", "120", "--quiet"])
    captured = capsys.readouterr()
    assert rc == 3
    text = captured.out + captured.err
    assert "infeasible" in text
    assert re.search(r"diagnosis\s+: screen: out of reach for starts 0\.0-120\.0 s", text), text


def test_cli_window_refuses_a_negative_window(tmp_path: Path, chaser, paper_request, motion0, capsys) -> None:
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 40.0, "neg")
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(tmp_path / "p.json"), "--window-s", "-1", "--quiet"])
    assert rc == 2
    assert "--window-s" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()


def test_cli_window_refuses_a_state_at_contact(tmp_path: Path, capsys) -> None:
    rc = cli_main(["plan", "--scenario", str(SCENARIO), "--output", str(tmp_path / "p.json"), "--window-s", "10", "--quiet"])
    assert rc == 2
    assert "state_time" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()


@pytest.mark.slow
def test_cli_window_stretches_to_the_next_pass_with_the_nodes_bound(tmp_path: Path, chaser, paper_request, motion0, capsys) -> None:
    """130 s before the paper's start the next pass of the grasp point is reached from a start
    within 72 s only by a ~64 s approach: the CLI plans it with the node's default bound
    (``--stretch-tf-max`` 90 s) and, held to the scenario's 60 s, answers infeasible (exit 3)."""
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 130.0, "d130")
    out = tmp_path / "plan.json"
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(out), "--window-s", "72", "--quiet"])
    assert rc == 0, capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["status"] == "solved" and data["window"]["stretched"] and data["window"]["stretch_tf_max_s"] == 90.0
    assert 60.0 < data["t"][-1] <= 90.0 and data["solve"]["clearance_rows"] == "smooth_min"
    out.unlink()
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(out), "--window-s", "72", "--stretch-tf-max", "0", "--quiet"])
    assert rc == 3 and json.loads(out.read_text())["status"] == "infeasible"


@pytest.mark.parametrize(
    ("flag", "value", "why"),
    [
        ("--stretch-tf-max", "-1", "--stretch-tf-max must be in [0, 3600] s"),
        ("--stretch-tf-max", "nan", "--stretch-tf-max must be in [0, 3600] s"),
        ("--stretch-tf-max", "1e9", "--stretch-tf-max must be in [0, 3600] s"),
        ("--verdict-iterations", "-1", "--verdict-iterations must be in [0, 100000]"),
        ("--verdict-iterations", "100001", "--verdict-iterations must be in [0, 100000]"),
    ],
)
def test_cli_window_refuses_a_bad_search_option(tmp_path: Path, chaser, paper_request, motion0, capsys, flag: str, value: str, why: str) -> None:
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 40.0, "bad")
    rc = cli_main(["plan", "--scenario", str(f), "--output", str(tmp_path / "p.json"), "--window-s", "72", flag, value, "--quiet"])
    assert rc == 2
    assert why in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()


def test_the_cli_and_the_node_default_to_the_same_stretch_bound() -> None:
    from ff_planner.online.params import defaults
    from ff_planner.window import DEFAULT_STRETCH_TF_MAX_S

    assert defaults()["stretch_tf_max_s"] == DEFAULT_STRETCH_TF_MAX_S


@pytest.mark.slow
def test_cli_window_passes_its_verdict_budget(tmp_path: Path, chaser, paper_request, motion0) -> None:
    """The plan file records the budget the search had: the default, or none for 0 (D = 40:
    the paper's window, the first attempt verifies either way)."""
    f = _t0_scenario(tmp_path, chaser, paper_request, motion0, 40.0, "d40")
    for value, want in (([], VERDICT_ITERATIONS), (["--verdict-iterations", "0"], None)):
        out = tmp_path / f"plan{len(value)}.json"
        assert cli_main(["plan", "--scenario", str(f), "--output", str(out), "--window-s", "72", "--quiet", *value]) == 0
        data = json.loads(out.read_text())
        assert data["window"]["verdict_iterations"] == want and data["window"]["verdict_expired"] is False
