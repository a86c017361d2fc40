"""The node's 1 Hz status on ``/diagnostics``: what it says, from what the node knows.

ERROR while configure has failed; WARN when the last plan did not succeed (its status's
level, ``ff_planner.ros.status``), an input went stale (older than its ``max_*_age_s``), or
inputs came while the node was not active (dropped, counted per topic until it is); else OK.
The message starts with the node's state (``idle`` when it is ready for estimates).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticStatus

from ff_planner.online.params import NodeConfig
from ff_planner.ros.status import diagnostic_level
from ff_planner.status import PlanStatus

__all__ = ["Beat", "heartbeat", "stale_inputs", "counts_text"]


@dataclass(frozen=True)
class Beat:
    """What the node knows at one beat (times on its clock, s)."""

    state: str
    lifecycle: str
    model_error: str = ""
    active: bool = False
    dropped: Mapping[str, int] = field(default_factory=dict)
    kept: Mapping[str, int] = field(default_factory=dict)
    stale: tuple[str, ...] = ()
    last_status: str = "none"
    queued: int = 0
    plans: int = 0
    received_age_s: Mapping[str, float] = field(default_factory=dict)


def counts_text(counts: Mapping[str, int]) -> str:
    """``target/odometry 12, joint_states 40``."""
    return ", ".join(f"{topic} {n}" for topic, n in counts.items())


def stale_inputs(cfg: NodeConfig, received_s: Mapping[str, float], now_s: float) -> tuple[str, ...]:
    """Inputs that were received and then stopped: older than their ``max_*_age_s``."""
    limits = {"target/odometry": cfg["max_estimate_age_s"]}
    if cfg["chaser_state_source"] == "measured":
        limits.update({"joint_states": cfg["max_chaser_state_age_s"], "chaser/odometry": cfg["max_chaser_state_age_s"]})
    return tuple(
        f"{topic} {now_s - received_s[topic]:.1f} s ago"
        for topic, limit in limits.items()
        if topic in received_s and now_s - received_s[topic] > limit
    )


def heartbeat(beat: Beat) -> tuple[bytes, str, dict[str, str]]:
    """The status's level, message and key/values for ``beat`` (module text)."""
    dropped = dict(beat.dropped) if not beat.active else {}
    kept = dict(beat.kept) if not beat.active else {}
    counts = {f"dropped {topic}": str(n) for topic, n in dropped.items()}
    counts.update({f"kept {topic}": str(n) for topic, n in kept.items()})
    said = f"dropped before active: {counts_text(dropped)}" if dropped else ""
    if kept:
        said += ("; " if said else "") + f"chaser state kept for when active: {counts_text(kept)}"
    if beat.model_error:
        message = beat.model_error + (f"; {said}" if said else "")
        return DiagnosticStatus.ERROR, message, {"state": "error", "lifecycle": beat.lifecycle, **counts}
    stale = beat.stale if beat.active else ()
    last_level = diagnostic_level(PlanStatus(beat.last_status)) if beat.last_status != "none" else DiagnosticStatus.OK
    level = max(last_level, DiagnosticStatus.WARN if stale or dropped else DiagnosticStatus.OK)
    message = beat.state + (f"; {said}" if said else "") + f"; last plan: {beat.last_status}"
    if stale:
        message += f"; stale input: {', '.join(stale)}"
    values = {
        "state": beat.state,
        "lifecycle": beat.lifecycle,
        "queued": str(beat.queued),
        "plans": str(beat.plans),
        "last_status": beat.last_status,
    }
    values.update({f"{topic} age_s": f"{age:.2f}" for topic, age in beat.received_age_s.items()})
    values.update(counts)
    return level, message, values
