"""Figures of a plan, like the paper's Fig. 3-4 plus joint states and the capture geometry.

One PNG, six panels: (a) joint torques, (b) angular momenta L_b, L_bm, L_p, L_c and L_t
along the chaser's momentum axis -L_t/|L_t|, (c) joint angles, (d) joint rates, (e) the grasp frame's
path with the target and the arm (joint origins to the grasp frame, by forward kinematics of
the plan) drawn at three instants (x-y plane of the world), (f) base angular rate.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ff_planner.model.robot import Chaser
from ff_planner.plan import Plan
from ff_planner.target import TargetMotion, quat_to_matrix

__all__ = ["plot_plan"]


def _outline(motion: TargetMotion, t: float) -> np.ndarray:
    """The target body's outline in the world x-y plane at t (a rectangle in the plane)."""
    hx, hy, _ = motion.body.semi_axes
    corners = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0], [-hx, -hy, 0]])
    R, _ = motion.rotation_and_rate(t)
    return motion.com_position(t) + corners @ R.T


def _chaser_of(plan: Plan) -> Chaser | None:
    """The plan's chaser, loaded from its URDF (None if that cannot be done: the arm is then
    not drawn)."""
    from ff_planner.errors import FFPlannerError
    from ff_planner.model import load_chaser
    from ff_planner.paths import resolve_repo_path

    try:
        return load_chaser(resolve_repo_path(plan.urdf), plan.root_joint, plan.grasp_frame)  # type: ignore[arg-type]
    except (FFPlannerError, OSError, ValueError):
        return None


def plot_plan(plan: Plan, path: str | Path, *, title: str | None = None, chaser: Chaser | None = None) -> Path:
    """Draw the plan's figure into ``path`` (PNG); returns the path. ``chaser``: the plan's
    (default: loaded from the plan's URDF), for the arm in panel (e)."""
    t = plan.t
    names = plan.joint_names
    L_t = np.asarray(plan.momentum.L_t)
    # project on the chaser's momentum axis -L_t: the pre-loaded base starts positive
    axis = -L_t / np.linalg.norm(L_t) if np.linalg.norm(L_t) > 0 else np.array([0.0, 0.0, 1.0])
    fig, ax = plt.subplots(3, 2, figsize=(12, 12))
    (a_tau, a_L), (a_q, a_v), (a_xy, a_w) = ax

    for j, n in enumerate(names):
        a_tau.plot(t, plan.tau[:, j], label=n)
    a_tau.set(title="(a) joint torques", xlabel="t [s]", ylabel="tau [N m]")
    a_tau.legend(fontsize=8)

    comp = {k: np.asarray(getattr(plan.momentum, k)) @ axis for k in ("L_b", "L_bm", "L_p")}
    a_L.plot(t, comp["L_b"], label="L_b (base)")
    a_L.plot(t, comp["L_bm"], label="L_bm (arm)")
    a_L.plot(t, comp["L_p"], label="L_p = r_g x P", alpha=0.6)
    a_L.plot(t, comp["L_b"] + comp["L_bm"] + comp["L_p"], "k--", label="L_c (chaser)")
    a_L.axhline(float(L_t @ axis), color="r", ls=":", label="L_t (target)")
    a_L.set(
        title="(b) angular momenta along the chaser's momentum axis (-L_t)",
        xlabel="t [s]",
        ylabel="L [N m s]",
    )
    a_L.legend(fontsize=8)

    for j, n in enumerate(names):
        a_q.plot(t, np.degrees(plan.q_arm[:, j]), label=n)
        a_v.plot(t, np.degrees(plan.v_arm[:, j]), label=n)
    a_q.set(title="(c) joint angles", xlabel="t [s]", ylabel="phi [deg]")
    a_v.set(title="(d) joint rates", xlabel="t [s]", ylabel="dphi/dt [deg/s]")
    a_q.legend(fontsize=8)

    motion = plan.target
    tf = plan.tf
    for tt, style in ((0.0, ":"), (0.5 * tf, "--"), (tf, "-")):
        o = _outline(motion, tt)
        a_xy.plot(o[:, 0], o[:, 1], "r" + style, lw=1, label=f"target at t = {tt:.1f} s")
    gp = np.array([motion.grasp(tt)[0] for tt in t])
    a_xy.plot(gp[:, 0], gp[:, 1], "r", alpha=0.4, lw=3, label="grasp point")
    a_xy.plot(plan.grasp_position[:, 0], plan.grasp_position[:, 1], "b", label="grasp frame (plan)")
    a_xy.plot(*plan.grasp_position[-1, :2], "bo")
    arm = chaser if chaser is not None else (_chaser_of(plan) if len(t) >= 2 else None)
    if arm is not None:
        from ff_planner.arm_pose import arm_chains

        for chain, tt, style in zip(arm_chains(arm, plan, np.array([0.0, 0.5 * tf, tf])), (0.0, 0.5 * tf, tf), (":", "--", "-"), strict=True):
            a_xy.plot(chain[:, 0], chain[:, 1], "g" + style, marker="o", ms=3, lw=1.5, label=f"arm at t = {tt:.1f} s")
    for k, style in ((0, ":"), (-1, "-")):
        R = quat_to_matrix(plan.base_orientation[k])
        c = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [-1, -1, 0]]) @ R.T + plan.base_position[k]
        a_xy.plot(c[:, 0], c[:, 1], "k" + style, lw=1, label="chaser base at t_0" if k == 0 else "chaser base at t_f")
    a_xy.set(title="(e) capture geometry (world x-y)", xlabel="x [m]", ylabel="y [m]")
    a_xy.set_aspect("equal", adjustable="datalim")
    a_xy.legend(fontsize=7, loc="lower right")

    a_w.plot(t, np.degrees(plan.base_angular_velocity @ axis), label="w_b along the axis")
    a_w.set(title="(f) base angular rate", xlabel="t [s]", ylabel="w_b [deg/s]")

    fig.suptitle(title or f"{plan.scenario}: {plan.status}, t_f = {tf:.2f} s, |L_b(t_f)| / |L_t| = {plan.summary.L_b_tf_ratio:.3f}")
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=90)
    plt.close(fig)
    return p
