"""Where the chaser's arm is along a plan: its joint origins and grasp frame (world frame)
at given times, by Pinocchio forward kinematics of the plan's base pose and arm angles.
The RViz markers (``ff_planner.ros.convert``) and the plan figure (``ff_planner.plots``)
draw the same chains."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ff_planner.model.robot import Chaser
from ff_planner.plan import Plan

__all__ = ["arm_chains"]


def arm_chains(chaser: Chaser, plan: Plan, times: np.ndarray) -> list[np.ndarray]:
    """For each time in ``times`` (s, clipped to the plan's samples: the sample at or after
    it), the points of the arm's chain, shape (n_joints + 1, 3), m, world: the origin of each
    joint after the root (the base's origin first), then the grasp frame."""
    m, d = chaser.model, chaser.model.createData()
    t = np.asarray(plan.t, dtype=float)
    fid = chaser.grasp_frame_id()
    chains = []
    for tk in np.asarray(times, dtype=float):
        k = int(np.clip(np.searchsorted(t, tk), 0, len(t) - 1))
        q = chaser.configuration(plan.q_arm[k], plan.base_position[k], plan.base_orientation[k])
        pin.framesForwardKinematics(m, d, q)
        pts = [d.oMi[j].translation.copy() for j in range(1, m.njoints)] + [d.oMf[fid].translation.copy()]
        chains.append(np.array(pts))
    return chains
