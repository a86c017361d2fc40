"""Names of the capture NLP's rows, for the reasons a failed solve gives ("dynamics defect of
joint_2 rate at node 4: violated by 0.03")."""

from __future__ import annotations

import numpy as np

from ff_planner.ocp.problem import CaptureProblem
from ff_planner.transcription.base import Transcription

__all__ = ["RowLabels"]


class RowLabels:
    """The rows of one ``TranscribedNLP`` by block (``slices``: block name -> rows of g)."""

    def __init__(self, problem: CaptureProblem, transcription: Transcription, slices: dict[str, slice], clearance_rows: str) -> None:
        self.problem, self.transcription, self._slices, self.clearance_rows = problem, transcription, slices, clearance_rows
        layout = problem.layout
        self.nx = layout.nx
        arm = problem.chaser.arm_joint_names
        base = ["base x", "base y", "base yaw"] if layout.planar else [f"base xi_{c}" for c in ("x", "y", "z", "rx", "ry", "rz")]
        self._joint_names = arm
        self._state_names = base + [f"{j} position" for j in arm] + [f"{j} rate" for j in arm]

    def label(self, block: str, r: int) -> str:
        """Name, node and component of row ``r`` of constraint block ``block``."""
        problem, layout = self.problem, self.problem.layout
        if block == "defects":
            node = int(self.transcription.defect_nodes[r // self.nx])
            return f"dynamics defect of {self._state_names[r % self.nx]} at node {node}"
        if block == "control":
            return f"control of {self._joint_names[r % layout.nu]} at node 0 (the transcription's own equality)"
        if block == "grasp":
            return f"grasp at t_f: {problem.grasp_equality_names[r]}"
        if block == "alignment":
            return "grasp at t_f: approach axis direction"
        if block == "grasp_full":
            return f"grasp at t_f: {problem.grasp_full_names[r]}"
        if block == "full_alignment":
            return "grasp at t_f: tool roll direction"
        if block == "eq6":
            return ("Eq. 6 at t_f: |L_bm| <= |L_t|", "Eq. 6 at t_f: L_bm . L_t < 0")[r]
        if block == "kinetic_energy":
            return "kinetic energy at t_f"
        if block == "clearance":
            if self.clearance_rows == "smooth_min":
                return f"clearance at node {r} (smooth minimum over the {problem.n_clearances} pairs)"
            n = problem.n_clearances
            return f"clearance {problem.clearance_names[r % n]} at node {r // n}"
        if block == "mid_arm":
            n = layout.nx - layout.arm_s.start
            return f"limit of {self._state_names[layout.arm_s.start + r % n]} between nodes (point {r // n})"
        return f"torque limit of {self._joint_names[r % layout.nu]} between nodes (point {r // layout.nu})"

    def most_violated(self, g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray, top: int = 5) -> list[str]:
        """The ``top`` most violated constraints at ``g``: name, node and amount."""
        amount = np.maximum(lbg - g, g - ubg)
        order = [int(k) for k in np.argsort(-amount)[:top] if amount[k] > 0]
        out = []
        for k in order:
            block = next(name for name, sl in self._slices.items() if sl.start <= k < sl.stop)
            out.append(f"{self.label(block, k - self._slices[block].start)}: violated by {amount[k]:.3g}")
        return out
