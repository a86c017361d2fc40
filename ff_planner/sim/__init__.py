"""Closed-loop simulation of a capture: noisy estimates, re-planning, a tracking controller
and a free-floating Pinocchio plant (``ff-planner simulate``)."""

from ff_planner.sim.closed_loop import SCHEMA, Contact, Replan, SimResult, SimSettings, simulate
from ff_planner.sim.noise import NOISE_MODELS, NoiseModel, load_noise

__all__ = ["SCHEMA", "Contact", "Replan", "SimResult", "SimSettings", "simulate", "NOISE_MODELS", "NoiseModel", "load_noise"]
