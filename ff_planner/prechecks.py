"""Checks of a request before any solve: what makes it ill-posed (refused, ``RequestError``)
and what makes it surely infeasible (answered ``infeasible`` at once, with the reason).

Ill-posed, for a planar root (the chaser moves in the world x-y plane through the base's z):
the target's angular velocity must be along z, its centre of mass must not move along z, its
approach axis must lie in the plane and the grasp point must be in the grasp frame's plane.
The NLP drops the out-of-plane parts, so beyond GNC-noise tolerances (``PLANE_TILT_DEG``,
``PLANE_OFFSET_M``, ``PLANE_SPEED_MPS``) the request is refused naming the field; within
them the projection is reported (``plane_projection``), never silent.

Surely infeasible:
  * reach: with zero linear momentum (Eq. 12) the chaser's centre of mass c never moves, and
    any point of the chaser is within R_max = sum_i (m_i / M) l_i of it, with l_i the length
    of the kinematic chain from body i's centre of mass to the grasp frame (joint offsets
    added up: a triangle-inequality bound, whatever the configuration). A grasp point farther
    than R_max from c at every admissible contact time cannot be reached;
  * collision at t_0 and the swept volume: the arm at rest at t_0 against the target's body
    along its rotation over the planning window (one revolution at most), with coal. An
    overlap of depth delta at t - t_0 later is refused only if delta > v_max (t - t_0)
    (v_max below bounds the speed of every point of the chaser): the arm could not leave in
    time. For a state given at contact, only if that holds for every admissible t_f (t_0 =
    -t_f). An arm that merely starts where the target will pass is left to the NLP, whose
    clearance rows make it move;
  * grasp speed and rate: with joint rates |dphi_i| <= r_i (revolute arm), the grasp frame
    can neither move nor turn as fast as some grasp features do. Let Sigma = sum_i r_i, c the
    chaser's centre of mass (fixed: P = 0), L_c its conserved angular momentum about c
    (|L_c| = |L_t| with the pre-load), I_b the base's inertia. Writing each body's angular
    velocity w_k = w_b + delta_k (|delta_k| <= Sigma) and its velocity relative to c as
    w_b x (p_k - c) + u_k, the angular momentum about c is L_c = I_lock(q) w_b + H(q) dphi
    with I_lock >= I_b (every parallel-axis term is positive semi-definite) and
    |H dphi| <= sum_k (lambda_max(I_k) Sigma + m_k rho_k (D_k + D_bar)): D_k =
    sum_{i before k} r_i l_ik bounds body k's velocity from the arm rates with the base held
    (l_ik the chain from joint i to k's centre of mass), so |u_k| <= D_k + D_bar (D_bar the
    mass-weighted mean), and rho_k bounds |p_k - c| as R_max does for the tool. Hence
      |w_b| <= W_b = (|L_c| + |H dphi|_max) / lambda_min(I_b),
      |w_tool| <= W_b + Sigma,    |v_tool| <= (W_b + Sigma) R_max   (v_c = 0).
    A grasp feature faster than |v_tool| (its velocity at contact, for every admissible t_f),
    or a target spinning faster than |w_tool| (the component the grasp must match), cannot
    be matched. The bounds are loose (they hold in every configuration) and catch gross
    mismatches only: a fast spinner or a far grasp point for slow joints.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ff_planner.errors import RequestError
from ff_planner.model.robot import Chaser
from ff_planner.momentum import momentum_to_balance
from ff_planner.request import CaptureRequest
from ff_planner.target import TargetMotion

__all__ = [
    "Finding",
    "plane_problems",
    "plane_projection",
    "check_plane",
    "reach_bound",
    "arm_reach",
    "tool_speed_bounds",
    "infeasibility",
    "SWEEP_STEP_DEG",
]

PLANE_TILT_DEG = 2.0
"""Largest tilt of the spin axis or the approach axis out of a planar chaser's plane, deg."""
PLANE_OFFSET_M = 0.02
"""Largest distance of the grasp point from the grasp frame's plane, m."""
PLANE_SPEED_MPS = 0.01
"""Largest centre-of-mass speed out of the plane, m/s."""
SWEEP_STEP_DEG = 2.0
"""Rotation of the target between two poses of the swept-volume check, deg."""
MAX_CONTACT_SAMPLES = 2000


@dataclass(frozen=True)
class Finding:
    """A named reason a request cannot be planned: ``check`` names the check, ``field`` the
    request field at fault (if one is), ``reason`` says why with the numbers."""

    check: str
    reason: str
    field: str = ""

    def __str__(self) -> str:
        return f"{self.check}: {self.reason}"


def _plane_deviations(chaser: Chaser, request: CaptureRequest) -> list[tuple[str, str, float, float]]:
    """(field, what, deviation, tolerance) of each out-of-plane quantity of the request."""
    st, body = request.target_state, request.target_body
    motion = TargetMotion(body, st)
    if motion.is_steady_rotation:
        spins = np.asarray(st.angular_velocity, dtype=float)[None, :]
    else:  # a tumbling target: its angular velocity over every time the plan can reach
        span = np.linspace(-request.tf_max_s, 0.0, 61)
        if not request.state_at_tf:
            span = span + request.tf_max_s
        spins = motion.rotations_and_rates(st.t + span)[1]
    tilt = max(
        (math.degrees(math.atan2(float(np.linalg.norm(w[:2])), abs(float(w[2])))) for w in spins if np.linalg.norm(w) > 0),
        default=0.0,
    )
    v_z = abs(float(np.asarray(st.com_velocity, dtype=float)[2]))
    g, _, axis = motion.grasp(st.t)
    m, d = chaser.model, chaser.model.createData()
    pin.framesForwardKinematics(m, d, request.q0)
    plane_z = float(d.oMf[chaser.grasp_frame_id()].translation[2])
    axis_tilt = math.degrees(math.asin(min(1.0, abs(float(axis[2])) / float(np.linalg.norm(axis)))))
    tumbling = "" if motion.is_steady_rotation else " (at its farthest: the body tumbles, its spin is not about a principal axis)"
    return [
        ("target.angular_velocity", f"spin axis tilted {tilt:.3g} deg out of the x-y plane's normal{tumbling}", tilt, PLANE_TILT_DEG),
        ("target.com_velocity", f"centre of mass moves at {v_z:.3g} m/s along z", v_z, PLANE_SPEED_MPS),
        (
            "target.grasp_point_body",
            f"grasp point {abs(g[2] - plane_z):.3g} m from the grasp frame's plane z = {plane_z:.3g} m",
            abs(g[2] - plane_z),
            PLANE_OFFSET_M,
        ),
        ("target.approach_axis_body", f"approach axis tilted {axis_tilt:.3g} deg out of the x-y plane", axis_tilt, PLANE_TILT_DEG),
    ]


def plane_problems(chaser: Chaser, request: CaptureRequest) -> list[Finding]:
    """What puts the target out of a planar chaser's plane beyond the tolerances (empty for a
    free flyer)."""
    if not chaser.planar:
        return []
    return [
        Finding("planar target", f"{what} (at most {tol:g})", field)
        for field, what, value, tol in _plane_deviations(chaser, request)
        if value > tol
    ]


def plane_projection(chaser: Chaser, request: CaptureRequest) -> list[str]:
    """The out-of-plane parts within the tolerances that the planar NLP drops (to report)."""
    if not chaser.planar:
        return []
    return [f"{field}: {what}, projected onto the plane" for field, what, value, tol in _plane_deviations(chaser, request) if 1e-9 < value <= tol]


def check_plane(chaser: Chaser, request: CaptureRequest) -> None:
    """Raise RequestError naming the first field that puts the target out of the plane."""
    problems = plane_problems(chaser, request)
    if problems:
        p = problems[0]
        raise RequestError(f"{p.field}: {p.reason} (a planar chaser captures in the x-y plane)")


class _Chains:
    """Lengths of the kinematic chain between joint frames and bodies' centres of mass,
    added up joint offset by joint offset (triangle-inequality bounds on the distances in any
    configuration)."""

    def __init__(self, chaser: Chaser) -> None:
        self.model = m = chaser.model
        fid = chaser.grasp_frame_id()
        self.tool_joint = m.frames[fid].parentJoint
        self.tool_offset = float(np.linalg.norm(m.frames[fid].placement.translation))
        self.bodies = range(1, m.njoints)
        self.mass = {j: float(m.inertias[j].mass) for j in self.bodies}
        self.total = sum(self.mass.values())
        self.lever = {j: float(np.linalg.norm(m.inertias[j].lever)) for j in self.bodies}

    def _up(self, j: int) -> list[int]:
        out = [j]
        while j > 0:
            j = self.model.parents[j]
            out.append(j)
        return out

    def joints(self, a: int, b: int) -> float:
        """Bound on the distance between the frames of joints a and b."""
        up_a, up_b = self._up(a), self._up(b)
        common = next(j for j in up_a if j in up_b)
        links = up_a[: up_a.index(common)] + up_b[: up_b.index(common)]
        return float(sum(np.linalg.norm(self.model.jointPlacements[j].translation) for j in links))

    def to_tool(self, k: int) -> float:
        """Bound on |p_tool - p_k| (p_k: body k's centre of mass)."""
        return self.lever[k] + self.joints(k, self.tool_joint) + self.tool_offset

    def between(self, j: int, k: int) -> float:
        """Bound on |p_j - p_k| (centres of mass)."""
        return self.lever[j] + self.joints(j, k) + self.lever[k]

    def mean(self, f: Callable[[int], float]) -> float:
        """Mass-weighted mean of f(k) over the bodies."""
        return sum(self.mass[k] / self.total * f(k) for k in self.bodies)


def reach_bound(chaser: Chaser) -> float:
    """R_max of the module text: no point of the grasp frame is farther from the chaser's
    centre of mass, in any configuration, m."""
    chains = _Chains(chaser)
    return chains.mean(chains.to_tool)


def arm_reach(chaser: Chaser) -> tuple[int, float]:
    """(the shoulder: the first joint after the root on the grasp frame's chain, its reach:
    no configuration puts the grasp frame farther from that joint's frame than this [m],
    the chain's joint offsets added up)."""
    chains = _Chains(chaser)
    chain = chains._up(chains.tool_joint)[::-1]  # universe, root, shoulder, ..., tool joint
    shoulder = chain[2] if len(chain) > 2 else chains.tool_joint
    return shoulder, chains.joints(shoulder, chains.tool_joint) + chains.tool_offset


def tool_speed_bounds(chaser: Chaser, rate_limits: np.ndarray, momentum_about_com: float) -> tuple[float, float]:
    """(|v_tool| bound [m/s] relative to the centre of mass, |w_tool| bound [rad/s]) of the
    module text, for arm rate limits ``rate_limits`` (rad/s) and |L_c| = ``momentum_about_com``
    (N m s). Infinite if an arm joint is not revolute (a prismatic rate is a speed)."""
    m = chaser.model
    if any(m.joints[j].shortname() not in ("JointModelRZ", "JointModelRY", "JointModelRX", "JointModelRevoluteUnaligned")
           for j in range(2, m.njoints)):
        return math.inf, math.inf
    chains = _Chains(chaser)
    sigma = float(np.sum(np.abs(rate_limits)))
    rate = {j: abs(float(rate_limits[j - 2])) for j in range(2, m.njoints)}  # arm joint j -> r

    def drift(k: int) -> float:
        """Bound on |w_k|, body k's velocity from the arm rates with the base held still."""
        return sum(rate[i] * (chains.joints(i, k) + chains.lever[k]) for i in chains._up(k) if i in rate)

    drift_mean = chains.mean(drift)
    h = 0.0
    for k in chains.bodies:
        rho = chains.mean(functools.partial(chains.between, k=k))
        turning = sigma if k in rate or any(i in rate for i in chains._up(k)) else 0.0
        h += float(np.linalg.eigvalsh(m.inertias[k].inertia).max()) * turning + chains.mass[k] * rho * (drift(k) + drift_mean)
    base = 1  # the root joint's body
    lam = float(np.linalg.eigvalsh(m.inertias[base].inertia).min())
    w_base = (momentum_about_com + h) / lam if lam > 0 else math.inf
    w_tool = w_base + sigma
    return w_tool * reach_bound(chaser), w_tool


def _contact_times(request: CaptureRequest) -> np.ndarray:
    """Times (of the request's target motion) at which contact may happen."""
    if request.state_at_tf:
        return np.array([request.target_state.t])
    n = int(min(MAX_CONTACT_SAMPLES, max(2, math.ceil((request.tf_max_s - request.tf_min_s) / 0.05) + 1)))
    return np.linspace(request.tf_min_s, request.tf_max_s, n)


def _sweep_times(request: CaptureRequest, motion: TargetMotion) -> np.ndarray:
    """Target times from t_0 of the manoeuvre over the window (one revolution at most)."""
    _, rate = motion.spin_axis_and_rate
    window = request.tf_max_s if rate == 0 else min(request.tf_max_s, 2 * math.pi / rate)
    n = 1 if rate == 0 else max(2, math.ceil(math.degrees(rate * window) / SWEEP_STEP_DEG) + 1)
    offsets = np.linspace(0.0, window, n)
    # a state given at contact is rewound: t_0 lies t_f before it, for any admissible t_f
    return offsets - request.tf_max_s if request.state_at_tf else offsets


def infeasibility(chaser: Chaser, request: CaptureRequest) -> list[Finding]:
    """The reasons ``request`` surely has no solution (empty if none is found)."""
    motion = request.target_motion
    m, d = chaser.model, chaser.model.createData()
    q0 = request.q0
    pin.centerOfMass(m, d, q0)
    com = np.array(d.com[0])
    out: list[Finding] = []

    # reach
    r_max = reach_bound(chaser)
    contact_times = _contact_times(request)
    grasp_positions, grasp_velocities, _ = motion.grasps(contact_times)
    dist = float(np.linalg.norm(grasp_positions - com, axis=1).min())
    if dist > r_max:
        window = "at contact" if request.state_at_tf else f"for every t_f in [{request.tf_min_s:g}, {request.tf_max_s:g}] s"
        out.append(
            Finding(
                "reach",
                f"the grasp point is at least {dist:.3f} m from the chaser's centre of mass {window}; "
                f"no configuration reaches farther than {r_max:.3f} m",
            )
        )

    # grasp speed and angular rate against what the rate limits allow
    v_max, w_max = tool_speed_bounds(chaser, request.limits(chaser).v_limit, float(np.linalg.norm(momentum_to_balance(chaser, request.q0, motion))))
    speed = float(np.linalg.norm(grasp_velocities, axis=1).min())
    when = "at contact" if request.state_at_tf else "at every admissible contact time"
    if speed > v_max:
        out.append(
            Finding(
                "grasp speed",
                f"the grasp point moves at {speed:.3f} m/s {when}; with joint rates within their limits "
                f"the grasp frame moves at most {v_max:.3f} m/s",
            )
        )
    # |w| of a tumbling (triaxial) body changes along its motion: the slowest at any admissible
    # contact time (as the speed above), for a steady or axisymmetric one |w(t_0)|
    rate = min(float(np.linalg.norm(w)) for w in motion.rotations_and_rates(contact_times)[1])
    if rate > w_max:
        out.append(
            Finding(
                "grasp rate",
                f"the target spins at {math.degrees(rate):.1f} deg/s {when}; with joint rates within their limits "
                f"the grasp frame turns at most {math.degrees(w_max):.1f} deg/s",
            )
        )

    # collision at t_0, and the volume the target sweeps while the arm is at rest there: an
    # overlap of depth delta at time t after the start t_0 dooms the plan only if no point of
    # the chaser can move delta by then (every point moves at most v_max, see the module text)
    scene = chaser.geometry.with_target(motion.body)
    geom = scene.model
    gdata = pin.GeometryData(geom)  # placements are re-read from ``geom`` at every update
    times = _sweep_times(request, motion)
    depths: list[tuple[float, float, str]] = []  # (t, overlap depth of the worst pair, its names)
    for t in scene.place_along(motion, times):
        pin.computeDistances(m, d, geom, gdata, q0)
        worst = min(range(len(geom.collisionPairs)), key=lambda k: gdata.distanceResults[k].min_distance)
        pair = geom.collisionPairs[worst]
        names = f"{geom.geometryObjects[pair.first].name} / {geom.geometryObjects[pair.second].name}"
        target_pair = scene.is_target(pair.first) or scene.is_target(pair.second)
        depth = -float(gdata.distanceResults[worst].min_distance)
        if not target_pair and depth > 0:
            out.append(Finding("swept volume", f"the chaser at t_0 is in collision with itself: {names}, {100 * depth:.1f} cm deep"))
            return out
        depths.append((float(t), depth, names))
    # the admissible starts: t_0 = 0, or t_0 = -t_f for every t_f when the state is at contact
    starts = [t for t, _, _ in depths if -request.tf_max_s - 1e-9 <= t <= -request.tf_min_s + 1e-9] if request.state_at_tf else [0.0]

    # v_max bounds the grasp frame's speed, at most R_max from the centre of mass; a point of
    # a link's surface can lie a little farther: twice the bound, to stay sure
    v_point = 2.0 * v_max

    def doom(t0: float) -> tuple[float, float, str] | None:
        for t, depth, names in depths:
            if t >= t0 - 1e-9 and depth > v_point * (t - t0):
                return t, depth, names
        return None

    dooms = [doom(t0) for t0 in starts]
    if starts and all(x is not None for x in dooms):
        t, depth, names = dooms[0]  # type: ignore[misc]
        if not request.state_at_tf and t == 0.0:
            reason = f"the chaser at t_0 is in collision: {names}, {100 * depth:.1f} cm deep"
        elif request.state_at_tf:
            reason = (
                f"the arm at t_0 is in collision with the target for every admissible t_f: {names} overlap by "
                f"{100 * depth:.1f} cm with the target as it is {-t:.1f} s before contact"
            )
        else:
            reason = (
                f"the arm at t_0 lies inside the volume the tumbling target sweeps: {names} overlap by {100 * depth:.1f} cm "
                f"{t:.2f} s later, farther than any point of the chaser can move by then ({v_point:.2f} m/s at most)"
            )
        out.append(Finding("swept volume", reason))
    return out
