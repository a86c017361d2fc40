"""The chaser model: numeric Pinocchio model and symbolic CasADi functions from one URDF."""

from ff_planner.model.robot import Chaser, RootJoint, load_chaser
from ff_planner.model.symbolic import SymbolicModel, find_bridge, load_symbolic_model, to_numpy

__all__ = [
    "Chaser",
    "RootJoint",
    "SymbolicModel",
    "find_bridge",
    "load_chaser",
    "load_symbolic_model",
    "to_numpy",
]
