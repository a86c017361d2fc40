"""The outcome of one planning attempt, as one enumeration shared by the core, the plan file
(``status``) and the ROS layer (``ff_planner.ros.status`` maps it to PlanResult codes)."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["PlanStatus", "IPOPT_INFEASIBLE", "IPOPT_STOPPED"]


class PlanStatus(StrEnum):
    """Why a plan is, or is not, one to execute. Only ``SOLVED`` publishes trajectories.

    The values are the words written into the plan file's ``status``.
    """

    SOLVED = "solved"
    """Both solver steps converged and every verification check passed."""
    INFEASIBLE = "infeasible"
    """IPOPT proved the constraints cannot be met (or restoration failed)."""
    NOT_CONVERGED = "not_converged"
    """IPOPT stopped without a solution for another reason (iteration limit, ...)."""
    TIMEOUT = "timeout"
    """The solver time limit was reached."""
    CANCELLED = "cancelled"
    """The plan was cancelled while it ran."""
    VERIFICATION_FAILED = "verification_failed"
    """A solution was found but failed a verification check (``ff_planner.verify``)."""
    REFUSED = "refused"
    """The input was refused before any work."""
    LATE = "late"
    """Solved and verified, but ready after its planned start: not published (a trajectory
    never starts in the past)."""
    SUPERSEDED = "superseded"
    """A newer estimate replaced this one before it was planned."""
    ERROR = "error"
    """An internal error."""

    @property
    def solved(self) -> bool:
        return self is PlanStatus.SOLVED


IPOPT_INFEASIBLE = frozenset({"Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility"})
"""IPOPT return statuses that mean the problem is infeasible."""
IPOPT_STOPPED = "User_Requested_Stop"
"""IPOPT's status when the iteration callback stopped it (time limit or cancel)."""
