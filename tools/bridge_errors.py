"""Largest error of each bridge function against numeric Pinocchio over random states.

usage: .venv/bin/python tools/bridge_errors.py [N_STATES]
Prints one line per (chaser, root joint, function) and the overall maximum.
"""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin

from ff_planner.model import load_chaser, to_numpy
from ff_planner.paths import config_dir


def main(n: int) -> int:
    overall = 0.0
    for urdf in ("chaser_planar.urdf", "chaser_3d.urdf"):
        for root in ("planar", "free_flyer"):
            c = load_chaser(config_dir() / "urdf" / urdf, root, "grasp_tool")
            m, d, s = c.model, c.model.createData(), c.symbolic
            rng = np.random.default_rng(1)
            err: dict[str, float] = {}

            def note(name: str, a: object, b: np.ndarray, err: dict[str, float] = err) -> None:
                e = float(np.abs(to_numpy(a).reshape(np.shape(b)) - b).max())
                err[name] = max(err.get(name, 0.0), e)

            for _ in range(n):
                q, v = c.random_state(rng)
                tau = rng.normal(size=m.nv)
                note("aba", s.aba(q, v, tau), pin.aba(m, d, q, v, tau))
                note("rnea", s.rnea(q, v, tau), pin.rnea(m, d, q, v, tau))
                M = pin.crba(m, d, q)
                note("crba", s.crba(q), np.triu(M) + np.triu(M, 1).T)
                note("nle", s.nle(q, v), pin.nonLinearEffects(m, d, q, v))
                Ag, hg, com = s.ccrba(q, v)
                note("ccrba", Ag, pin.ccrba(m, d, q, v))
                note("kinetic_energy", s.kinetic_energy(q, v), pin.computeKineticEnergy(m, d, q, v))
                pin.forwardKinematics(m, d, q, v)
                pin.updateFramePlacements(m, d)
                fid = m.getFrameId("grasp_tool")
                p, R = s.frame_placement("grasp_tool")(q)
                note("frame_placement", p, d.oMf[fid].translation)
                vl, va = s.frame_velocity("grasp_tool")(q, v)
                ref = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
                note("frame_velocity", np.concatenate([np.ravel(vl), np.ravel(va)]), ref.vector)
            for name, e in err.items():
                print(f"{urdf:<20} {root:<10} {name:<16} {e:.2e}")
            overall = max(overall, *err.values())
    print(f"largest error over {n} states per case: {overall:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 50))
