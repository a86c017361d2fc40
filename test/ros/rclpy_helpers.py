"""In-process rclpy helpers for tests: one Context per test, bounded spinning."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor


@contextmanager
def ros_context(domain_id: int | None = None) -> Iterator[tuple[Context, SingleThreadedExecutor]]:
    """A fresh rclpy Context with its own executor, shut down afterwards; on ``domain_id``
    if given (a test that counts endpoints must not see other tests' lingering ones)."""
    ctx = Context()
    if domain_id is None:
        rclpy.init(context=ctx)
    else:
        rclpy.init(context=ctx, domain_id=domain_id)
    executor = SingleThreadedExecutor(context=ctx)
    try:
        yield ctx, executor
    finally:
        executor.shutdown()
        ctx.try_shutdown()


def spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool], timeout_s: float) -> bool:
    """Spin until ``done()`` or ``timeout_s`` elapsed; True if done."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if done():
            return True
        executor.spin_once(timeout_sec=0.05)
    return done()


SC_COM = (0.3149, 5.2615)
"""The paper's generic S/C target's centre of mass in the inertial frame, m."""


def paper_sc_odometry(stamp: Any, lead_s: float, spin_deg_s: float = -5.0) -> Odometry:
    """The paper's S/C target estimated at ``stamp`` (a builtin_interfaces Time): spinning
    at ``spin_deg_s`` about z, in the paper's pose (yaw 0) ``lead_s`` after the stamp."""
    o = Odometry()
    o.header.frame_id, o.child_frame_id = "inertial", "target"
    o.header.stamp = stamp
    o.pose.pose.position.x, o.pose.pose.position.y = SC_COM
    yaw = -math.radians(spin_deg_s) * lead_s
    o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    o.twist.twist.angular.z = math.radians(spin_deg_s)
    return o
