"""check_chaser_state: the door of joint_states + chaser/odometry refuses what is missing,
stale, inconsistent, non-finite or implausible, and converts what passes to Pinocchio's q, v."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from ff_planner.errors import RefusedInput
from ff_planner.ros.validate import check_chaser_state

NOW = 1000.0


def _msgs(chaser, stamp: float = NOW - 0.05):
    t = Time(sec=int(stamp), nanosec=int(round((stamp % 1) * 1e9)))
    js = JointState(name=list(chaser.arm_joint_names) + ["gripper"], position=[0.1, -0.2, 0.3, -0.4, 0.0], velocity=[0.01, 0.0, -0.01, 0.0, 0.0])
    js.header.stamp = t
    o = Odometry()
    o.header.stamp, o.header.frame_id, o.child_frame_id = t, "inertial", "base_link"
    o.pose.pose.position.x, o.pose.pose.position.y = 0.5, -0.25
    yaw = 0.3
    o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    o.twist.twist.linear.x, o.twist.twist.angular.z = 0.02, -0.05
    return js, o


def _check(chaser, js, o):
    return check_chaser_state(js, o, chaser, inertial_frame="inertial", now_s=NOW, max_age_s=0.5, max_spin_rate_deg_s=30.0)


def test_a_good_state_becomes_q_and_v(planar_chaser) -> None:
    js, o = _msgs(planar_chaser)
    s = _check(planar_chaser, js, o)
    np.testing.assert_allclose(s.q, [0.5, -0.25, math.cos(0.3), math.sin(0.3), 0.1, -0.2, 0.3, -0.4], atol=1e-12)
    np.testing.assert_allclose(s.v, [0.02, 0.0, -0.05, 0.01, 0.0, -0.01, 0.0], atol=1e-12)
    assert s.stamp_s == pytest.approx(NOW - 0.05)


def _set(msg, path: str, value) -> None:
    *head, last = path.split(".")
    obj = msg
    for part in head:
        obj = getattr(obj, part)
    setattr(obj, last, value)


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (lambda js, o: (None, o), "nothing received on joint_states"),
        (lambda js, o: (js, None), "nothing received on chaser/odometry"),
        (lambda js, o: (js, _with(o, "header.frame_id", "map")), "expected the inertial frame"),
        (lambda js, o: (js, _with(o, "pose.pose.position.x", math.nan)), "non-finite"),
        (lambda js, o: (js, _with(o, "twist.twist.linear.y", math.inf)), "non-finite"),
        (lambda js, o: (js, _with(o, "twist.twist.angular.z", 1e200)), "turns at"),
        (lambda js, o: (js, _with(o, "pose.pose.orientation.w", 0.0)), "unit quaternion"),
        (lambda js, o: (js, _with(o, "pose.pose.position.z", 0.5)), "planar chaser"),
        (lambda js, o: (js, _with(o, "twist.twist.angular.x", 0.1)), "planar chaser"),
        (lambda js, o: (js, _with(o, "header.stamp", Time(sec=int(NOW) - 5))), "stale"),
        (lambda js, o: (_with(js, "header.stamp", Time(sec=int(NOW) + 5)), o), "in the future"),
        (lambda js, o: (_with(js, "header.stamp", Time(sec=int(NOW) - 1, nanosec=700_000_000)), o), "apart"),
        (lambda js, o: (_with(js, "velocity", []), o), "velocities"),
        (lambda js, o: (_with(js, "name", ["joint_2", "joint_3", "joint_4", "gripper", "x"]), o), "joint_1"),
        (lambda js, o: (_with(js, "position", [1e308, 0.0, 0.0, 0.0, 0.0]), o), "outside its limits"),
        (lambda js, o: (_with(js, "position", [math.nan, 0.0, 0.0, 0.0, 0.0]), o), "non-finite"),
        (lambda js, o: (_with(js, "velocity", [1e308, 0.0, 0.0, 0.0, 0.0]), o), "rate limit"),
    ],
)
def test_a_bad_state_is_refused_with_the_reason(planar_chaser, change, reason) -> None:
    js, o = change(*_msgs(planar_chaser))
    with pytest.raises(RefusedInput, match=reason):
        _check(planar_chaser, js, o)


def _with(msg, path: str, value):
    _set(msg, path, value)
    return msg


def test_a_state_published_as_messages_comes_back_through_the_door(planar_chaser, chaser) -> None:
    """``convert.chaser_state_messages`` (what the simulator and the demo publish) is the
    inverse of ``check_chaser_state``, planar and 3D; a changed message does not come back."""
    from ff_planner.chaser_state import ChaserState
    from ff_planner.ros.convert import chaser_state_messages

    for ch, seed in ((planar_chaser, 1), (chaser, 2)):
        rng = np.random.default_rng(seed)
        q = ch.configuration(0.5 * (ch.q_arm_lower + ch.q_arm_upper) + 0.1)
        if not ch.planar:
            q[3:7] = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])
        else:
            q[:4] = [0.4, -0.3, math.cos(0.7), math.sin(0.7)]
        v = 0.02 * rng.normal(size=ch.model.nv)
        if ch.planar:
            v[:3] = [0.01, -0.02, 0.03]
        state = ChaserState(NOW - 0.1, q, v)
        js, o = chaser_state_messages(ch, state, "inertial")
        back = _check(ch, js, o)
        assert back.stamp_s == pytest.approx(state.stamp_s, abs=1e-9)
        np.testing.assert_allclose(back.q, q, atol=1e-12)
        np.testing.assert_allclose(back.v, v, atol=1e-12)
        o.twist.twist.angular.z += 0.01
        assert np.abs(_check(ch, js, o).v - v).max() == pytest.approx(0.01, abs=1e-12)
