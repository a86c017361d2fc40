"""Errors of the ff_planner core. Each says what failed and where (file, field, frame)."""

from __future__ import annotations

__all__ = ["FFPlannerError", "BridgeError", "ModelError"]


class FFPlannerError(Exception):
    """Base class of every error raised on purpose by ff_planner."""


class BridgeError(FFPlannerError):
    """The Pinocchio -> CasADi bridge is missing, failed, or wrote something unexpected."""


class ModelError(FFPlannerError):
    """A robot model (URDF, root joint, frame name) is invalid or inconsistent."""
