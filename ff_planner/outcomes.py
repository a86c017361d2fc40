"""The one table from an error to what each door answers with it.

Every error ff_planner raises on purpose is one of the classes of ``ff_planner.errors``; this
table says, for each, the ``PlanStatus`` a live service answers (the node's PlanResult code and
diagnostic level follow from it: ``ff_planner.ros.status``) and the exit code of ``ff-planner``:

============================  ===========  =========================================
error                          status       exit code
============================  ===========  =========================================
EnvironmentFailure (bridge)   ERROR        4 (``EXIT_ENVIRONMENT``: the machine)
ServiceClosed                 ERROR        4
ConfigError                   ERROR        4 (a bundled file: the installation)
RefusedInput, RequestError,   REFUSED      2 (``EXIT_INVALID``: the input)
ScenarioError, UsageError,
SettingsError, PlanFileError,
ModelError
FFPlannerError (any other)    ERROR        2
============================  ===========  =========================================

An unexpected exception (a bug) is ERROR in the node and a traceback in the CLI.
"""

from __future__ import annotations

from dataclasses import dataclass

from ff_planner.errors import (
    ConfigError,
    EnvironmentFailure,
    FFPlannerError,
    ModelError,
    PlanFileError,
    RefusedInput,
    RequestError,
    ScenarioError,
    ServiceClosed,
    SettingsError,
    UsageError,
)
from ff_planner.status import PlanStatus

__all__ = ["EXIT_OK", "EXIT_INVALID", "EXIT_NO_PLAN", "EXIT_ENVIRONMENT", "ErrorOutcome", "ERROR_TABLE", "outcome_of"]

EXIT_OK = 0
"""A verified plan (``ff-planner plan``), or the command did what it was asked."""
EXIT_INVALID = 2
"""The input (a scenario, an option, a file) is invalid: one line on stderr names it."""
EXIT_NO_PLAN = 3
"""No feasible plan (or capture); the plan file is still written and says why."""
EXIT_ENVIRONMENT = 4
"""The machine, not the input: the Pinocchio -> CasADi bridge, a compiler, a package."""


@dataclass(frozen=True)
class ErrorOutcome:
    """What a door answers with an error: the live service's status, the CLI's exit code,
    and a word for the kind (``environment``, ``invalid input``, ``internal``)."""

    status: PlanStatus
    exit_code: int
    kind: str


ERROR_TABLE: tuple[tuple[type[FFPlannerError], ErrorOutcome], ...] = (
    (EnvironmentFailure, ErrorOutcome(PlanStatus.ERROR, EXIT_ENVIRONMENT, "environment")),
    (ServiceClosed, ErrorOutcome(PlanStatus.ERROR, EXIT_ENVIRONMENT, "environment")),
    (ConfigError, ErrorOutcome(PlanStatus.ERROR, EXIT_ENVIRONMENT, "installation")),
    (RefusedInput, ErrorOutcome(PlanStatus.REFUSED, EXIT_INVALID, "invalid input")),
    (RequestError, ErrorOutcome(PlanStatus.REFUSED, EXIT_INVALID, "invalid input")),
    (ScenarioError, ErrorOutcome(PlanStatus.REFUSED, EXIT_INVALID, "invalid input")),
    (UsageError, ErrorOutcome(PlanStatus.REFUSED, EXIT_INVALID, "invalid input")),
    (SettingsError, ErrorOutcome(PlanStatus.REFUSED, EXIT_INVALID, "invalid input")),
    (PlanFileError, ErrorOutcome(PlanStatus.REFUSED, EXIT_INVALID, "invalid input")),
    (ModelError, ErrorOutcome(PlanStatus.REFUSED, EXIT_INVALID, "invalid input")),
)
"""Error class -> outcome, most specific first (``outcome_of`` takes the first that matches)."""

_OTHER = ErrorOutcome(PlanStatus.ERROR, EXIT_INVALID, "internal")


def outcome_of(exc: BaseException) -> ErrorOutcome:
    """The outcome of ``exc`` (module text); an exception not of ff_planner's is internal."""
    for kind, outcome in ERROR_TABLE:
        if isinstance(exc, kind):
            return outcome
    return _OTHER
