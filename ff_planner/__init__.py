"""ff_planner: momentum-managed capture trajectories for free-floating space manipulators.

The ROS-free core lives in this package (``ff_planner.model``, ``ff_planner.momentum``, ...);
the ROS 2 layer is ``ff_planner.ros`` and is the only part that imports rclpy.

Threads: importing ff_planner sets ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and
``MKL_NUM_THREADS`` (``THREAD_VARIABLES``) to 1 where they are unset, before numpy, casadi
(its OpenBLAS, MUMPS) or Pinocchio (libgomp) load, since these libraries read them once, when
they load. IPOPT's MUMPS on the planner's small KKT systems was slower and its iteration
count not repeatable with threads (a 30-node Chebyshev solve: 23 s and 211 iterations with
default threading, 6 s and 88 iterations single-threaded on a 2-core machine). A value the
user set is kept: ``OMP_NUM_THREADS=2 ff-planner plan ...`` runs with two. A program that
imports numpy before ff_planner has fixed numpy's threads already.
"""

import os as _os

__version__ = "0.1.0"

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""Environment variables that set the math libraries' thread counts; default 1 (see above)."""

for _name in THREAD_VARIABLES:
    _os.environ.setdefault(_name, "1")


def thread_settings() -> dict[str, str]:
    """The thread variables in force (recorded in the bench results)."""
    return {name: _os.environ.get(name, "") for name in THREAD_VARIABLES}


__all__ = ["__version__", "THREAD_VARIABLES", "thread_settings"]
