"""The one table from the core's ``PlanStatus`` to the ROS interface: the ``PlanResult``
status code and the ``/diagnostics`` level of each outcome."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus

from ff_planner.status import PlanStatus
from ff_planner_msgs.msg import PlanResult

__all__ = ["STATUS_TABLE", "result_code", "diagnostic_level"]

_OK, _WARN, _ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR

STATUS_TABLE: dict[PlanStatus, tuple[int, bytes]] = {
    PlanStatus.SOLVED: (PlanResult.STATUS_SOLVED, _OK),
    PlanStatus.INFEASIBLE: (PlanResult.STATUS_INFEASIBLE, _WARN),
    PlanStatus.NOT_CONVERGED: (PlanResult.STATUS_INFEASIBLE, _WARN),
    PlanStatus.TIMEOUT: (PlanResult.STATUS_TIMEOUT, _WARN),
    PlanStatus.CANCELLED: (PlanResult.STATUS_CANCELLED, _WARN),
    PlanStatus.REFUSED: (PlanResult.STATUS_REFUSED, _WARN),
    PlanStatus.SUPERSEDED: (PlanResult.STATUS_SUPERSEDED, _OK),
    PlanStatus.LATE: (PlanResult.STATUS_LATE, _WARN),
    PlanStatus.VERIFICATION_FAILED: (PlanResult.STATUS_VERIFICATION_FAILED, _ERROR),
    PlanStatus.ERROR: (PlanResult.STATUS_ERROR, _ERROR),
}
"""PlanStatus -> (PlanResult.STATUS_*, DiagnosticStatus level). Every status has a row."""


def result_code(status: PlanStatus) -> int:
    """The ``PlanResult.status`` of ``status``."""
    return STATUS_TABLE[status][0]


def diagnostic_level(status: PlanStatus) -> bytes:
    """The ``/diagnostics`` level of ``status``."""
    return STATUS_TABLE[status][1]
