"""Every error ff_planner raises on purpose. Each says what failed and where (file, field,
frame, step).

The hierarchy::

    FFPlannerError
      EnvironmentFailure  the machine, not the input: a compiler, an optional package, a cluster
        BridgeError       the Pinocchio -> CasADi bridge is missing or failed
      ModelError          a robot model (URDF, root joint, frame) is invalid
      ScenarioError       a scenario file or one of its fields is invalid
      RequestError        a planning request cannot be posed (e.g. an unsupported target motion)
      RefusedInput        an input from outside (message, parameter) is refused before any work
      UsageError          a command-line option is invalid
      SettingsError       planner or simulation settings are invalid (transcription, nodes, rates)
      PlanFileError       a plan file is unreadable or not a plan
      ConfigError         a bundled configuration file (parameter defaults) is incomplete
      ServiceClosed       the planning service was closed (shutdown) and plans nothing more

``ff_planner.outcomes`` maps each to what the node answers and the CLI's exit code.
"""

from __future__ import annotations

__all__ = [
    "FFPlannerError",
    "EnvironmentFailure",
    "BridgeError",
    "ModelError",
    "ScenarioError",
    "RequestError",
    "RefusedInput",
    "UsageError",
    "ConfigError",
    "ServiceClosed",
    "SettingsError",
    "PlanFileError",
]


class FFPlannerError(Exception):
    """Base class of every error raised on purpose by ff_planner."""


class EnvironmentFailure(FFPlannerError):
    """The machine, not the input: a compiler, an optional package or a cluster is missing or
    failed (``make setup`` or the package named in the text mends it)."""


class BridgeError(EnvironmentFailure):
    """The Pinocchio -> CasADi bridge is missing, failed, or wrote something unexpected."""


class ModelError(FFPlannerError):
    """A robot model (URDF, root joint, frame name) is invalid or inconsistent."""


class ScenarioError(FFPlannerError):
    """A scenario file is unreadable or a field is invalid. ``str()`` names file and field."""

    def __init__(self, source: str, field: str, reason: str) -> None:
        self.source = source
        self.field = field
        self.reason = reason
        super().__init__(f"{source}: {field}: {reason}" if field else f"{source}: {reason}")


class RequestError(FFPlannerError):
    """A planning request cannot be posed for this chaser (the reason names the field)."""


class RefusedInput(FFPlannerError):
    """An input from outside (a message, a parameter) that must not be planned for;
    ``str()`` is the reason, naming the topic and field."""


class UsageError(FFPlannerError):
    """A command-line option is invalid."""


class ConfigError(FFPlannerError):
    """A bundled configuration file (e.g. the node's parameter defaults) is incomplete."""


class ServiceClosed(FFPlannerError):
    """The planning service was closed (shutdown): it plans nothing more."""


class SettingsError(FFPlannerError):
    """Planner or simulation settings are invalid (a transcription, a node count, a rate)."""


class PlanFileError(FFPlannerError):
    """A plan file is unreadable, of another schema, or missing a field (``str()`` names the file)."""
