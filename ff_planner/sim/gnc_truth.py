"""The noise-free truth a streaming GNC client sends, and an independent replay of a plan file.

Truth: the paper's S/C target spinning SPIN_DEG_S about its centre of mass and the
pre-loaded chaser turning rigidly about its own (Eq. 12), both as they are phase_s before
the paper's start, on the client's clock (s). replay_plan_file: a plan file's torque
samples integrated with numeric Pinocchio (RK4 on the configuration manifold), as a user with
their own tools would."""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
import pinocchio as pin

from ff_planner.chaser_state import ChaserState, propagate, rewind
from ff_planner.model import Chaser, load_chaser
from ff_planner.momentum import momentum_to_balance, preload_base_velocity
from ff_planner.online.params import NodeConfig, defaults
from ff_planner.online.requests import target_body
from ff_planner.paths import config_dir, data_root
from ff_planner.request import TargetEstimate
from ff_planner.target import TargetMotion, TargetState

__all__ = [
    "SPIN_DEG_S",
    "PAPER_PERIOD_S",
    "PAPER_COM",
    "CHECKPOINT_S",
    "random_phase",
    "Truth",
    "paper_truth",
    "yaw_of",
    "wrap_deg",
    "replay_plan_file",
]


SPIN_DEG_S = -5.0


PAPER_PERIOD_S = 360.0 / abs(SPIN_DEG_S)
"""One target revolution, s (72 s): the phase is drawn in [0, this)."""


PAPER_COM = (0.3149, 5.2615, 0.0)
"""The target's centre of mass at the paper's start, m (its nozzle pointing at the chaser)."""


CHECKPOINT_S = 1.0
"""The truth chaser is kept every this many seconds of its march (queries propagate from the
nearest earlier one)."""


def random_phase(seed: int | None) -> float:
    """A phase D in [0, 72) s: seeded (reproducible) or, with None, from the OS's entropy."""
    return float(np.random.default_rng(seed).uniform(0.0, PAPER_PERIOD_S))


class Truth:
    """The noise-free scene at client time t (s; see the module text): the target's motion
    and the coasting chaser. Thread-safe; ``fork`` gives an independent copy (its own march),
    so that a long query (a check up to 80 s ahead) does not hold up the streaming."""

    def __init__(self, chaser: Chaser, target: TargetMotion, chaser0: ChaserState, phase_s: float) -> None:
        self.chaser = chaser
        self.target = target
        """Client time t -> the target (``TargetMotion`` with its reference at t = 0)."""
        self.chaser0 = chaser0
        """The chaser at t = 0 (stamp 0)."""
        self.phase_s = phase_s
        self._lock = threading.Lock()
        self._checkpoints: list[ChaserState] = [chaser0]
        self._cursor = chaser0

    def fork(self) -> Truth:
        return Truth(self.chaser, self.target, self.chaser0, self.phase_s)

    def chaser_at(self, t: float) -> ChaserState:
        """The chaser at client time t >= 0 (stamp t): coasting rigidly from t = 0, propagated
        from the latest state kept at or before t (the last answer, or a checkpoint every
        ``CHECKPOINT_S``): streaming queries step on by 20 ms at a time."""
        if t < 0:
            raise ValueError(f"the truth starts at t = 0, asked for t = {t}")
        with self._lock:
            k = int(t // CHECKPOINT_S)
            best = self._checkpoints[min(k, len(self._checkpoints) - 1)]
            if self._cursor.stamp_s <= t and self._cursor.stamp_s > best.stamp_s:
                best = self._cursor
            if t - best.stamp_s > CHECKPOINT_S:
                while len(self._checkpoints) <= k:
                    self._checkpoints.append(propagate(self.chaser, self._checkpoints[-1], CHECKPOINT_S))
                best = self._checkpoints[k]
            out = propagate(self.chaser, best, t - best.stamp_s) if t > best.stamp_s else best
            if out.stamp_s > self._cursor.stamp_s:
                self._cursor = out
            return out

    def estimate(self, t: float, stamp_s: float) -> TargetEstimate:
        """The target's true state at client time t as an estimate stamped ``stamp_s``."""
        st = self.target.state_at(t)
        return TargetEstimate(stamp_s, st.com_position, st.com_velocity, st.orientation, st.angular_velocity)


def paper_truth(phase_s: float, chaser: Chaser | None = None) -> Truth:
    """The paper's S/C target scene moved back by ``phase_s`` (the module text)."""
    cfg = NodeConfig(defaults())
    if chaser is None:
        chaser = load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", cfg["root_joint"], cfg["grasp_frame"])
    body = target_body(cfg)
    at_paper_start = TargetState(
        0.0, np.array(PAPER_COM), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, math.radians(SPIN_DEG_S)])
    )
    paper = TargetMotion(body, at_paper_start)
    target = paper.retimed(-phase_s)
    q_start = chaser.configuration(np.radians(cfg["arm_initial_positions_deg"]))
    v_start = preload_base_velocity(chaser, q_start, momentum_to_balance(chaser, q_start, paper))
    chaser0 = rewind(chaser, ChaserState(phase_s, q_start, v_start), phase_s)
    return Truth(chaser, target, ChaserState(0.0, chaser0.q, chaser0.v), phase_s)


# -- the checks ---------------------------------------------------------------------------------
def yaw_of(quat_xyzw: np.ndarray) -> float:
    x, y, z, w = quat_xyzw
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def wrap_deg(a_rad: float) -> float:
    return abs(math.degrees(math.atan2(math.sin(a_rad), math.cos(a_rad))))


def replay_plan_file(data: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The grasp frame's position and velocity (world) at t_f from the plan file alone: its
    initial state, its torques linearly interpolated, classical RK4 on the manifold with four
    steps per sample, Pinocchio's ABA (the method of test/test_plan_replay.py, independent of
    ``ff_planner.verify``). Planar root joint."""
    model = pin.buildModelFromUrdf(str(data_root() / data["urdf"]), pin.JointModelPlanar())
    model.gravity = pin.Motion.Zero()
    d = model.createData()
    p0, quat = np.array(data["base_position"][0]), np.array(data["base_orientation"][0])
    R = pin.Quaternion(quat[3], *quat[:3]).toRotationMatrix()
    v_lin = R.T @ np.array(data["base_linear_velocity"][0])
    w = R.T @ np.array(data["base_angular_velocity"][0])
    q = np.concatenate([p0[:2], [R[0, 0], R[1, 0]], data["q_arm"][0]])
    v = np.concatenate([v_lin[:2], [w[2]], data["v_arm"][0]])
    t, tau = np.array(data["t"]), np.array(data["tau"])
    steps = 4 * (len(t) - 1)
    h = t[-1] / steps
    full = np.zeros(model.nv)

    def acc(time_s: float, qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
        full[3:] = [np.interp(time_s, t, col) for col in tau.T]
        return np.asarray(pin.aba(model, d, qq, vv, full))

    for k in range(steps):
        s = k * h
        a1 = acc(s, q, v)
        a2 = acc(s + h / 2, pin.integrate(model, q, h / 2 * v), v + h / 2 * a1)
        a3 = acc(s + h / 2, pin.integrate(model, q, h / 2 * (v + h / 2 * a1)), v + h / 2 * a2)
        a4 = acc(s + h, pin.integrate(model, q, h * (v + h / 2 * a2)), v + h * a3)
        q = pin.integrate(model, q, h / 6 * (6 * v + h * (a1 + a2 + a3)))
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    pin.forwardKinematics(model, d, q, v)
    pin.updateFramePlacements(model, d)
    fid = model.getFrameId(data["grasp_frame"])
    return d.oMf[fid].translation.copy(), pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED).linear.copy()
