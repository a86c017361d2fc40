"""The capture problem as data: state map, objectives, constraints, parameters (no solver)."""
