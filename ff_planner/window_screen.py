"""The capture-window screen (ff_planner.window holds its types and horizons): where in a
window the grasp point is within the arm's reach of the chaser coasting there, decided on a
grid of starts without an NLP (screen_starts). Times in s after the request's state time,
positions in m (inertial frame)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ff_planner.chaser_state import ChaserState, momentum_of, propagate
from ff_planner.errors import RequestError
from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_to_balance, preload_base_velocity
from ff_planner.prechecks import arm_reach, reach_bound, tool_speed_bounds
from ff_planner.request import CaptureRequest
from ff_planner.window import (
    CONTACT_STEP_S,
    LOOK_BACK_S,
    RECEDING_SPAN_S,
    SHOULDER_SLACK_M,
    SHOULDER_STEP_S,
    StartScreen,
    WindowScreen,
    start_grid_step,
)

__all__ = ["ChaserCoast", "screen_starts"]


class ChaserCoast:
    """The chaser's state at start offsets s >= 0, marched forward from the request's state
    at t = 0 (queries in increasing order propagate only the difference; an earlier query
    propagates from t = 0 again)."""

    def __init__(self, chaser: Chaser, request: CaptureRequest) -> None:
        self.chaser = chaser
        self.assumed = request.v0 is None
        if self.assumed:
            v0 = preload_base_velocity(chaser, request.q0, momentum_to_balance(chaser, request.q0, request.target_motion))
        else:
            v0 = np.asarray(request.v0, dtype=float)
        self._origin = ChaserState.checked(chaser, 0.0, request.q0, v0, "the request's chaser state")
        self._last = self._origin

    def at(self, offset_s: float) -> ChaserState:
        """The chaser ``offset_s`` after the request's state time (stamp = offset_s)."""
        if not (math.isfinite(offset_s) and offset_s >= 0):
            raise RequestError(f"a start offset must be finite and >= 0 s, got {offset_s}")
        base = self._last if self._last.stamp_s <= offset_s else self._origin
        state = propagate(self.chaser, base, offset_s - base.stamp_s)
        self._last = state
        return state

    def momentum(self) -> np.ndarray:
        """h = (P, L), conserved over the wait."""
        return momentum_of(self.chaser, self._origin.q, self._origin.v)


def screen_starts(
    chaser: Chaser,
    request: CaptureRequest,
    first_s: float,
    horizon_s: float,
    *,
    max_lead_s: float,
    step_s: float | None = None,
) -> WindowScreen:
    """Screen the starts first_s, first_s + step, ..., first_s + horizon_s (offsets after the
    request's state time) with the bounds of the module text.

    Args:
        first_s: the earliest start, s (>= 0).
        horizon_s: how far the starts go beyond it, s (>= 0).
        max_lead_s: a start whose aim (the nearest admissible contact) is later than this
            after it is "early", s.
        step_s: spacing of the starts (default ``start_grid_step``), s.
    """
    if request.state_at_tf:
        raise RequestError("a capture window needs the target's state at the start (state_time: t0), not at contact")
    if not (math.isfinite(first_s) and first_s >= 0 and math.isfinite(horizon_s) and horizon_s >= 0):
        raise RequestError(f"window: the first start and the horizon must be finite and >= 0 s, got {first_s} and {horizon_s}")
    step = start_grid_step(request) if step_s is None else float(step_s)
    n_starts = max(1, int(math.floor(horizon_s / step + 1e-9)) + 1)
    offsets = first_s + step * np.arange(n_starts)

    motion = request.target_motion
    tf_min, tf_max = float(request.tf_min_s), float(request.tf_max_s)
    # from before the first admissible contact: a run of admissible contacts that began
    # earlier is seen whole (its nearest point may lie before the first start can reach it)
    before = CONTACT_STEP_S * math.ceil(min(tf_max, LOOK_BACK_S) / CONTACT_STEP_S)
    contact0 = first_s + tf_min - before
    n_contact = int(math.ceil((offsets[-1] + tf_max - contact0) / CONTACT_STEP_S)) + 1
    contact = contact0 + CONTACT_STEP_S * np.arange(n_contact)
    Rs, ws = motion.rotations_and_rates(contact)
    c0 = np.asarray(motion.state.com_position, dtype=float)
    vc = np.asarray(motion.state.com_velocity, dtype=float)
    r = np.einsum("kij,j->ki", Rs, np.asarray(motion.body.grasp_point_body, dtype=float))
    grasp = c0 + np.outer(contact - motion.state.t, vc) + r
    grasp_v = vc + np.cross(ws, r)

    coast = ChaserCoast(chaser, request)
    h = coast.momentum()
    m, d = chaser.model, chaser.model.createData()
    pin.centerOfMass(m, d, request.q0)
    com0 = np.array(d.com[0])
    mass = float(sum(inertia.mass for inertia in m.inertias))
    com = com0 + np.outer(contact, h[:3] / mass)

    shoulder_joint, arm_m = arm_reach(chaser)
    shoulder = _shoulder_track(chaser, coast, shoulder_joint, contact)
    arm_dist = np.linalg.norm(grasp - shoulder, axis=1)
    r_max = reach_bound(chaser)
    L_c = h[3:] - np.cross(com0, h[:3])  # the chaser's angular momentum about its own centre of mass
    v_max, w_max = tool_speed_bounds(chaser, request.limits(chaser).v_limit, float(np.linalg.norm(L_c)))
    dist = np.linalg.norm(grasp - com, axis=1)
    in_reach = dist <= r_max
    slow = np.linalg.norm(grasp_v, axis=1) <= v_max
    calm = np.linalg.norm(ws, axis=1) <= w_max
    facing = in_reach & slow & calm & (arm_dist <= arm_m + SHOULDER_SLACK_M)
    checks = (
        ("out of reach", in_reach),
        ("grasp speed", in_reach & slow),
        ("grasp rate", in_reach & slow & calm),
        ("arm turned away", facing),
    )
    ok = checks[-1][1]
    next_ok = _next_true(ok)
    # runs of consecutive admissible contact times, and the nearest (deepest) time of each
    run_id = np.cumsum(np.concatenate([[ok[0]], ok[1:] & ~ok[:-1]])) - 1
    run_deepest: dict[int, int] = {}
    run_last: dict[int, int] = {}
    for r in np.unique(run_id[ok]):
        members = np.flatnonzero(ok & (run_id == r))
        run_deepest[int(r)] = int(members[np.argmin(dist[members])])
        run_last[int(r)] = int(members[-1])

    starts: list[StartScreen] = []
    for s in offsets:
        i0 = int(round((s + tf_min - contact[0]) / CONTACT_STEP_S))
        i1 = min(n_contact - 1, int(math.floor((s + tf_max - contact[0]) / CONTACT_STEP_S + 1e-9)))
        j = next_ok[i0] if i0 < n_contact else n_contact
        if j > i1:
            reason = next(name for name, mask in checks if not mask[i0 : i1 + 1].any())
            starts.append(StartScreen(float(s), reason, math.inf, math.inf, math.inf, math.inf))
            continue
        run = int(run_id[j])
        deepest, last = run_deepest[run], run_last[run]
        aim = float(contact[deepest] - s)
        end = float(contact[min(last, i1)] - s)
        if aim < tf_min - 1e-9 and end < tf_min + RECEDING_SPAN_S:
            reason = "past"  # nearest before this start can reach it, and out of reach soon after
        elif aim > max_lead_s:
            reason = "early"
        else:
            reason = "ok"
        starts.append(StartScreen(float(s), reason, aim, float(contact[j] - s), float(dist[deepest]), end, float(max_lead_s)))
    return WindowScreen(tuple(starts), r_max, v_max, w_max, arm_m)


def _shoulder_track(chaser: Chaser, coast: ChaserCoast, joint: int, times: np.ndarray) -> np.ndarray:
    """The shoulder joint's position (world) at ``times`` (s after the request's state time,
    either sign) on the chaser's coast, from RK4 steps of ``SHOULDER_STEP_S`` (forward from
    t = 0, backward by ``rewind`` before it) interpolated linearly: a screening heuristic,
    not the planner's propagation."""
    m, d = chaser.model, chaser.model.createData()
    lo = SHOULDER_STEP_S * math.floor(min(0.0, float(times[0])) / SHOULDER_STEP_S)
    hi = SHOULDER_STEP_S * math.ceil(max(0.0, float(times[-1])) / SHOULDER_STEP_S)
    grid = np.arange(round(lo / SHOULDER_STEP_S), round(hi / SHOULDER_STEP_S) + 1) * SHOULDER_STEP_S
    origin = coast.at(0.0)
    states: dict[int, ChaserState] = {}
    for sign in (1, -1):
        state = origin if sign > 0 else ChaserState(0.0, origin.q, -origin.v)  # backward: the motion reversed
        for k, t in enumerate(grid):
            if sign * t < 0 or (sign < 0 and t == 0):
                continue
            steps = round(abs(t) / SHOULDER_STEP_S)
            while round(abs(state.stamp_s) / SHOULDER_STEP_S) < steps:
                state = propagate(chaser, state, SHOULDER_STEP_S, max_step_s=SHOULDER_STEP_S)
            states[k] = state
    points = np.empty((len(grid), 3))
    for k in range(len(grid)):
        pin.forwardKinematics(m, d, states[k].q)
        points[k] = d.oMi[joint].translation
    return np.stack([np.interp(times, grid, points[:, i]) for i in range(3)], axis=1)


def _next_true(mask: np.ndarray) -> np.ndarray:
    """For each index i, the smallest j >= i with mask[j] (len(mask) if none)."""
    n = len(mask)
    out = np.full(n + 1, n, dtype=int)
    for i in range(n - 1, -1, -1):
        out[i] = i if mask[i] else out[i + 1]
    return out[:n]
