"""Scenario YAML: the bundled files load; broken ones are refused naming file and field."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ff_planner.paths import config_dir
from ff_planner.scenario import ScenarioError, load_scenario

SCENARIOS = config_dir() / "scenarios"
SC = SCENARIOS / "paper_sc_target.yaml"


def test_bundled_scenarios_reproduce_section_5() -> None:
    sc = load_scenario(SC)
    vega = load_scenario(SCENARIOS / "paper_vega_rb.yaml")
    for s in (sc, vega):
        np.testing.assert_allclose(np.degrees(s.chaser.q_arm0), [-60, 45, 45, -30])
        np.testing.assert_allclose(np.degrees(s.target.state.angular_velocity), [0, 0, -5])
        assert s.problem.nodes == 30 and s.problem.kappa == (1.0, 0.02, 0.001)
        assert s.problem.tf_max_s == 60.0
        # the grasp point at contact is the paper's r_gf
        grasp = s.target.state.com_position + s.target.body.grasp_point_body
        np.testing.assert_allclose(grasp[:2], [0.3149, 3.6615], atol=1e-12)
    assert sc.target.body.mass == 868.92 and sc.target.body.inertia[2, 2] == 579.28
    assert vega.target.body.mass == 999.6 and vega.target.body.inertia[2, 2] == 1228.47
    r, length = vega.target.body.size
    assert 999.6 * (3 * r**2 + length**2) / 12 == pytest.approx(1228.47, abs=0.01)
    # nozzle 0.6 m / 0.9 m from the bodies
    assert abs(sc.target.body.grasp_point_body[1]) - 1.0 == pytest.approx(0.6)
    assert abs(vega.target.body.grasp_point_body[1]) - length / 2 == pytest.approx(0.9, abs=1e-4)


def _broken(tmp_path: Path, edit) -> Path:
    data = yaml.safe_load(SC.read_text())
    edit(data)
    p = tmp_path / "broken.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


BROKEN = {
    "negative_mass": (lambda d: d["target"].__setitem__("mass", -1.0), "target.mass", "must be in [0.001, 1e+07] kg, got -1"),
    "nan": (lambda d: d["target"].__setitem__("com_position", [0.0, float("nan"), 0.0]), "target.com_position", "finite"),
    "wrong_type": (lambda d: d["problem"].__setitem__("nodes", "thirty"), "problem.nodes", "integer"),
    "bad_quaternion": (lambda d: d["target"].__setitem__("orientation", [0, 0, 0, 2]), "target.orientation", "unit quaternion"),
    "missing": (lambda d: d["target"].pop("inertia"), "target.inertia", "missing"),
    "bad_inertia": (lambda d: d["target"].__setitem__("inertia", [[1, 0, 0], [0, 1, 0], [0, 0, 5]]), "target.inertia", "triangle"),
    "tf_order": (lambda d: d["problem"].__setitem__("tf_max_s", 0.5), "problem.tf_max_s", "must be > tf_min_s"),
    "shape": (lambda d: d["target"].__setitem__("shape", "sphere"), "target.shape", "one of"),
    "urdf": (lambda d: d["chaser"].__setitem__("urdf", "config/urdf/nope.urdf"), "chaser.urdf", "does not exist"),
    "sample_period": (lambda d: d["problem"].__setitem__("sample_period_s", -0.01), "problem.sample_period_s", "must be in [0.001, 0.1] s"),
    "tf_guess_outside": (lambda d: d["problem"].__setitem__("tf_guess_s", 90.0), "problem.tf_guess_s", "must be within [tf_min_s, tf_max_s]"),
    "tf_guess_type": (lambda d: d["problem"].__setitem__("tf_guess_s", "soon"), "problem.tf_guess_s", "must be a number"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_field_is_named(tmp_path: Path, case: str) -> None:
    edit, field, reason = BROKEN[case]
    path = _broken(tmp_path, edit)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.field == field
    assert str(path) in str(err.value) and field in str(err.value) and reason in str(err.value)


def test_bad_yaml_names_the_line(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\ntarget: [1, 2\n")
    with pytest.raises(ScenarioError, match=r"bad.yaml: invalid YAML at line \d+"):
        load_scenario(p)


@pytest.mark.parametrize("case", ["negative_mass", "nan", "wrong_type"])
def test_cli_exit_2_with_one_line(tmp_path: Path, case: str) -> None:
    edit, field, _ = BROKEN[case]
    path = _broken(tmp_path, edit)
    exe = Path(sys.prefix) / "bin" / "ff-planner"
    proc = subprocess.run(
        [str(exe), "plan", "--scenario", str(path), "--output", str(tmp_path / "p.json")], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and field in lines[0]
    assert not (tmp_path / "p.json").exists()


UNKNOWN = {
    # issue #24: each of these was silently ignored (the margin stayed 0.05, the match 'axis')
    "misspelled_margin": (
        lambda d: d["problem"].__setitem__("colision_margin_m", 0.30),
        "problem.colision_margin_m",
        "did you mean 'collision_margin_m'?",
    ),
    "misspelled_match": (lambda d: d["target"].__setitem__("grasp_mtch", "full"), "target.grasp_mtch", "did you mean 'grasp_match'?"),
    "unknown_section": (lambda d: d.__setitem__("solver", {"tol": 1e-8}), "solver", "unknown field"),
    "chaser_key": (lambda d: d["chaser"].__setitem__("base_orientaton", [0, 0, 0, 1]), "chaser.base_orientaton", "did you mean 'base_orientation'?"),
}


@pytest.mark.parametrize("case", sorted(UNKNOWN))
def test_an_unknown_key_is_refused_with_its_path_and_a_guess(tmp_path: Path, case: str) -> None:
    edit, field, reason = UNKNOWN[case]
    path = _broken(tmp_path, edit)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.field == field and reason in err.value.reason, str(err.value)


def test_a_missing_field_names_the_misspelling_beside_it(tmp_path: Path) -> None:
    def misspell(d: dict) -> None:
        d["target"]["mas"] = d["target"].pop("mass")

    with pytest.raises(ScenarioError) as err:
        load_scenario(_broken(tmp_path, misspell))
    assert err.value.field == "target.mass" and "missing (is 'mas' a misspelling of it?)" in err.value.reason


def test_a_relative_urdf_is_taken_from_the_scenario_folder_first(tmp_path: Path) -> None:
    # a user's scenario beside their own chaser.urdf (here a copy of the planar chaser's)
    own = tmp_path / "mine"
    own.mkdir()
    (own / "chaser.urdf").write_text((config_dir() / "urdf" / "chaser_planar.urdf").read_text())
    data = yaml.safe_load(SC.read_text())
    data["chaser"]["urdf"] = "chaser.urdf"
    (own / "scenario.yaml").write_text(yaml.safe_dump(data))
    assert load_scenario(own / "scenario.yaml").chaser.urdf == (own / "chaser.urdf").resolve()
    # the bundled ones' paths (config/urdf/...) still resolve from the bundled files' root
    data["chaser"]["urdf"] = "config/urdf/chaser_planar.urdf"
    (own / "copied.yaml").write_text(yaml.safe_dump(data))
    assert load_scenario(own / "copied.yaml").chaser.urdf == config_dir() / "urdf" / "chaser_planar.urdf"
    # a file in neither place is refused naming both
    data["chaser"]["urdf"] = "elsewhere.urdf"
    (own / "lost.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=r"chaser\.urdf: file .*mine/elsewhere\.urdf or .*elsewhere\.urdf does not exist"):
        load_scenario(own / "lost.yaml")


def test_the_section_keys_are_what_the_reader_asks_for(monkeypatch) -> None:
    # the missing-field hint leaves out SECTION_KEYS (a valid key read later is no misspelling:
    # without tf_min_s it said "is 'tf_max_s' a misspelling of it?"); they must be the reader's
    from ff_planner import scenario as module

    asked: dict[str, set[str]] = {}
    original = module._Reader.refuse_unknown

    def record(self) -> None:
        asked[self.prefix] = set(self.asked)
        original(self)

    monkeypatch.setattr(module._Reader, "refuse_unknown", record)
    data = yaml.safe_load(SC.read_text())
    data["capture"] = {"lock_time_s": 5.0}  # the optional section, read only where it is given
    module.parse_scenario(data, str(SC))
    assert {k: set(v) for k, v in module.SECTION_KEYS.items()} == asked


def test_a_missing_field_beside_a_valid_one_gets_no_hint(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario(_broken(tmp_path, lambda d: d["problem"].pop("tf_min_s")))
    assert err.value.field == "problem.tf_min_s" and err.value.reason == "missing"


def test_the_capture_section_is_typed_here_and_ranged_where_the_simulation_takes_it(tmp_path: Path) -> None:
    """Issue #25: the envelope, lock and wheels are scenario parameters (``capture``); keys and
    types are checked on loading, ranges by ``CaptureSettings`` (the simulation's), both naming
    the field; its keys are ``CaptureSettings``'s."""
    import dataclasses

    from ff_planner.scenario import CAPTURE_KEYS
    from ff_planner.sim.capture import CaptureSettings
    from ff_planner.sim.study import ScenarioRig

    assert set(CAPTURE_KEYS) == {f.name for f in dataclasses.fields(CaptureSettings)}

    def with_capture(section: object, name: str) -> Path:
        data = yaml.safe_load(SC.read_text())
        data["capture"] = section
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data))
        return path

    good = load_scenario(with_capture({"position_tolerance_m": 0.05, "attitude_control": False, "wheel_torque_nm": 1}, "good.yaml"))
    assert good.capture == {"position_tolerance_m": 0.05, "attitude_control": False, "wheel_torque_nm": 1.0}
    assert load_scenario(SC).capture == {}
    with pytest.raises(ScenarioError, match=r"capture\.wheel_torque: unknown field; did you mean 'wheel_torque_nm'"):
        load_scenario(with_capture({"wheel_torque": 1.0}, "typo.yaml"))
    with pytest.raises(ScenarioError, match=r"capture\.attitude_control: must be true or false"):
        load_scenario(with_capture({"attitude_control": "yes"}, "bool.yaml"))
    with pytest.raises(ScenarioError, match=r"capture\.lock_time_s: must be > 0"):
        load_scenario(with_capture({"lock_time_s": -1}, "negative.yaml"))
    with pytest.raises(ScenarioError, match=r"capture: position_tolerance_m must be in \(0, 1\]"):
        ScenarioRig(with_capture({"position_tolerance_m": 3.0}, "wide.yaml"))  # refused before its nominal plan
