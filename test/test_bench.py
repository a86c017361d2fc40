"""``ff-planner bench`` (the core of ``make bench``) on a small case: every row verified,
the numbers it reports are the plans' own, the JSON and Markdown are written. No time is
asserted (times belong to the bench itself)."""

from __future__ import annotations

import json
import math

import pytest

from ff_planner.bench import MethodSpec, markdown_table, run_bench, write


@pytest.mark.slow
def test_bench_rows_carry_the_verified_plans_numbers(tmp_path) -> None:
    # 30 nodes: the scenario's own, which verifies without refinement (its NLPs are the other
    # tests' too); the refinement column is checked on a row that says it was refined, below
    spec = MethodSpec("chebyshev_lobatto, 30", "chebyshev_lobatto", 30)
    result = run_bench(["paper_vega_rb"], [spec], repeat=2, slsqp=False, say=lambda _t: None)
    (row,) = result["rows"]
    assert row["scenario"] == "paper_vega_rb" and row["method"] == "chebyshev_lobatto" and row["nodes"] == 30
    assert row["repeats"] == 2 and row["iterations"] > 0
    assert row["total_min_s"] <= row["total_s"] <= row["total_max_s"]
    assert row["step1_s"] > 0 and row["step2_s"] > 0 and row["build_s"] > 0
    # a plan's own accuracy and momentum split, finite and physical
    assert math.isfinite(row["grasp_error_m"]) and row["grasp_error_m"] >= 0
    assert 0.0 < row["L_b_ratio"] < 1.0 and 1.0 <= row["tf_s"] <= 60.0
    assert (row["status"] == "solved") == (row["failed_checks"] == [])
    assert result["threads"]["OMP_NUM_THREADS"]
    (replan,) = result["warm_replan"]
    assert replan["warm_started"] and replan["warm_status"] == "solved" and replan["cold_status"] == "solved"
    assert replan["warm_iterations"] < replan["cold_iterations"]  # step 2 only, from a close guess
    assert abs(replan["tf_warm_s"] - replan["tf_cold_s"]) < 0.1
    js, md = write(result, tmp_path)
    assert json.loads(js.read_text())["schema"] == "ff_planner.bench/1"
    text = md.read_text()
    # the nodes column says where the service's refinement ended: "30" when it verified on
    # the requested nodes, "30 → 45" when it was refined
    assert row["final_nodes"] == 30, "the scenario's own 30 nodes verify"
    assert text == markdown_table(result) and "| paper_vega_rb | chebyshev_lobatto, 30 | 30 |" in text
    refined = dict(result, rows=[dict(row, final_nodes=45)])
    assert "| paper_vega_rb | chebyshev_lobatto, 30 | 30 → 45 |" in markdown_table(refined)


def test_method_spec_parses_options_and_refuses_bad_ones() -> None:
    import pytest

    from ff_planner.errors import UsageError

    spec = MethodSpec.parse("hp_radau:31:smooth=1e-5:gn")
    assert (spec.method, spec.nodes, spec.control_smoothing, spec.clearance_hessian) == ("hp_radau", 31, 1e-5, "gauss_newton")
    assert MethodSpec.parse("trapezoidal:60").settings(20).clearance_hessian == "exact"
    plain = MethodSpec.parse("chebyshev_lobatto:30").settings(20)
    assert (plain.clearance_rows, plain.step1_clearance_rows) == ("pairs", "smooth_min")  # the defaults
    both = MethodSpec.parse("hp_radau:60:smin:s1pairs").settings(20)
    assert (both.clearance_rows, both.step1_clearance_rows) == ("smooth_min", "pairs")
    for bad in ("hp_radau", "hp_radau:x", "hp_radau:31:smooth=abc", "hp_radau:31:fast"):
        with pytest.raises(UsageError):
            MethodSpec.parse(bad)
