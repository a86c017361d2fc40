"""One table of bounds (``ff_planner.request_schema``): the scenario reader, the CLI, the
node's parameters and ``CaptureRequest.checked`` refuse the same out-of-range value with the
same bounds (issue #24: ``sample_period_s`` was > 0 in a scenario, (0, 1] on the CLI and
[0.001, 0.1] on the node, and a Python request was not checked at all)."""

from __future__ import annotations

import dataclasses as dc
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ff_planner.errors import RequestError
from ff_planner.model import load_chaser
from ff_planner.online.params import SPECS, ZERO_IS_UNSET, defaults, validate_changes
from ff_planner.paths import config_dir
from ff_planner.request_schema import REQUEST_FIELDS, check
from ff_planner.scenario import ScenarioError, load_scenario, request_from_scenario

SC = config_dir() / "scenarios" / "paper_sc_target.yaml"


@pytest.fixture(scope="module")
def request_():
    sc = load_scenario(SC)
    return request_from_scenario(sc, load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame))


def test_the_checker_refuses_what_is_out_of_bounds_and_only_that() -> None:
    assert check("sample_period_s", 0.01) is None and check("sample_period_s", 0.1) is None
    assert check("sample_period_s", 0.2) == "must be in [0.001, 0.1] s, got 0.2"
    assert check("kinetic_energy_max_j", 0.0) == "must be in (0, 1e+09] J, got 0"  # null is 'no bound', not 0
    assert check("nodes", 30) is None and "integer" in (check("nodes", 30.5) or "")
    assert "number" in (check("tf_min_s", "soon") or "") and "got inf" in (check("tf_max_s", float("inf")) or "")  # type: ignore[arg-type]


def test_every_node_parameter_of_a_field_has_its_bounds() -> None:
    by_name = {s.name: s for s in SPECS}
    for f in REQUEST_FIELDS:
        if f.node_param is None:
            continue
        lo = 0.0 if f.node_param in ZERO_IS_UNSET else f.lo  # 0 on the node: the field's None
        assert (by_name[f.node_param].lo, by_name[f.node_param].hi) == (lo, f.hi), f.node_param


@pytest.mark.parametrize(
    ("field", "node_param", "bad", "text"),
    [
        ("sample_period_s", "sample_period_s", 0.2, "must be in [0.001, 0.1] s, got 0.2"),
        ("collision_margin_m", "collision_margin_m", 1.5, "must be in [0, 1] m, got 1.5"),
        ("tf_max_s", "tf_max_s", 7200.0, "must be in [0.01, 3600] s, got 7200"),
    ],
)
def test_the_same_value_is_refused_alike_at_every_door(tmp_path: Path, request_, field: str, node_param: str, bad: float, text: str) -> None:
    # the scenario file
    data = yaml.safe_load(SC.read_text())
    data["problem"][field] = bad
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.field == f"problem.{field}" and err.value.reason == text
    # the node's parameters
    assert validate_changes(defaults(), {node_param: bad}, n_arm=None, frames=None, frozen=False) == f"{node_param} {text}"
    # a Python request
    with pytest.raises(RequestError, match=rf"request: {field} " + text.replace("[", r"\[").replace("]", r"\]")):
        dc.replace(request_, **{field: bad}).checked()


def test_the_cli_refuses_a_sample_period_with_the_same_bounds(tmp_path: Path) -> None:
    exe = Path(sys.prefix) / "bin" / "ff-planner"
    proc = subprocess.run(
        [str(exe), "plan", "--scenario", str(SC), "--output", str(tmp_path / "p.json"), "--sample-period", "0.2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2 and "--sample-period must be in [0.001, 0.1] s, got 0.2" in proc.stderr
    assert not (tmp_path / "p.json").exists()


def test_a_python_request_out_of_bounds_is_refused_by_the_service_before_planning(request_) -> None:
    from ff_planner.service import PlanningService

    service = PlanningService(load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool"))
    with pytest.raises(RequestError, match=r"request: kappa\[1\] must be in \[0, 1e\+06\]"):
        service.plan(dc.replace(request_, kappa=(1.0, -0.02, 0.001)))
    assert request_.checked() is request_


def test_a_scenario_maps_onto_the_node_parameters_it_sets() -> None:
    from ff_planner.online.params import scenario_parameters

    vega = load_scenario(config_dir() / "scenarios" / "paper_vega_rb.yaml")
    values = scenario_parameters(vega)
    assert values["target.mass"] == 999.6 and values["target.shape"] == "cylinder" and values["kappa"] == [1.0, 0.02, 0.001]
    assert values["kinetic_energy_max_j"] == 0.0  # null in the scenario: no bound, 0 on the node
    assert validate_changes(defaults(), values, n_arm=None, frames=None, frozen=False) is None
