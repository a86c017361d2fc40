"""The node's quality-of-service profiles."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["ESTIMATE_QOS", "REQUEST_QOS", "RESULT_QOS", "LATCHED_QOS"]

ESTIMATE_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
"""Best effort: matches both best-effort and reliable estimate publishers."""
REQUEST_QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
"""Reliable, deep enough for a burst of requests."""
RESULT_QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
"""Reliable, deep enough for a burst of requests' answers."""
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Transient local: late subscribers (RViz, Foxglove, a controller) get the last plan."""
