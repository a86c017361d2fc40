"""ff_planner: momentum-managed capture trajectories for free-floating space manipulators.

The ROS-free core lives in this package (``ff_planner.model``, ``ff_planner.momentum``, ...);
the ROS 2 layer is ``ff_planner.ros`` and is the only part that imports rclpy.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
