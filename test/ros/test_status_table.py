"""One table maps the core's PlanStatus to PlanResult codes and diagnostic levels."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus

from ff_planner.ros.status import STATUS_TABLE, diagnostic_level, result_code
from ff_planner.status import PlanStatus
from ff_planner_msgs.msg import PlanResult


def test_every_status_has_a_code_and_a_level() -> None:
    assert set(STATUS_TABLE) == set(PlanStatus)
    codes = {getattr(PlanResult, n) for n in dir(PlanResult) if n.startswith("STATUS_")}
    for status in PlanStatus:
        assert result_code(status) in codes
        assert diagnostic_level(status) in (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)


def test_codes_name_the_outcome() -> None:
    assert result_code(PlanStatus.SOLVED) == PlanResult.STATUS_SOLVED
    assert result_code(PlanStatus.SUPERSEDED) == PlanResult.STATUS_SUPERSEDED
    assert result_code(PlanStatus.CANCELLED) == PlanResult.STATUS_CANCELLED
    assert result_code(PlanStatus.VERIFICATION_FAILED) == PlanResult.STATUS_VERIFICATION_FAILED
    # only a solved plan is OK-and-solved; a failed verification is an error
    assert diagnostic_level(PlanStatus.SOLVED) == DiagnosticStatus.OK
    assert diagnostic_level(PlanStatus.VERIFICATION_FAILED) == DiagnosticStatus.ERROR
    # every code but INFEASIBLE (infeasible and not converged) names one status
    by_code: dict[int, list[PlanStatus]] = {}
    for status in PlanStatus:
        by_code.setdefault(result_code(status), []).append(status)
    shared = {c: s for c, s in by_code.items() if len(s) > 1}
    assert shared == {PlanResult.STATUS_INFEASIBLE: [PlanStatus.INFEASIBLE, PlanStatus.NOT_CONVERGED]}


def test_a_client_sees_the_planner_idle_only_in_its_own_status() -> None:
    from diagnostic_msgs.msg import DiagnosticArray, KeyValue

    from ff_planner.ros.convert import diagnostic_status, reports_idle

    assert reports_idle(DiagnosticArray(status=[diagnostic_status(DiagnosticStatus.OK, "idle", {"state": "idle"})]))
    assert not reports_idle(DiagnosticArray(status=[diagnostic_status(DiagnosticStatus.OK, "busy", {"state": "planning"})]))
    other = DiagnosticStatus(name="another node", values=[KeyValue(key="state", value="idle")])
    assert not reports_idle(DiagnosticArray(status=[other]))
