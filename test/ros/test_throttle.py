"""Refusals are reported once per kind per second, with the count of those suppressed."""

from __future__ import annotations

from ff_planner.ros.throttle import RefusalThrottle, refusal_kind


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_numbers_do_not_make_a_new_kind() -> None:
    assert refusal_kind("stamp is 3.2 s old (max 2.0)") == refusal_kind("stamp is -4e-3 s old (max 2)")
    assert refusal_kind("norm nan") == refusal_kind("norm 1.5")
    assert refusal_kind("target/odometry: frame 'map'") != refusal_kind("target/odometry: frame 'odom'")


def test_one_report_per_kind_per_period() -> None:
    clock = FakeClock()
    t = RefusalThrottle(period_s=1.0, clock=clock)
    assert t.admit("stamp is 3.0 s old") == 0
    reports = []
    for k in range(48):  # 16 Hz for 3 s (a binary step: exact times): the same kind, other numbers
        clock.t += 1 / 16
        got = t.admit(f"stamp is {3 + k / 16:.4f} s old")
        if got is not None:
            reports.append((k, got))
    # reported again each time a second has passed, saying how many were suppressed
    assert reports == [(15, 15), (31, 15), (47, 15)]
    assert t.admit("another reason") == 0  # another kind is not held back
    clock.t += 1.0
    assert t.admit("stamp is 9 s old") is not None


def test_a_wrong_throttle_would_be_caught() -> None:
    # every admit within the period is refused, even of a kind seen once
    clock = FakeClock()
    t = RefusalThrottle(period_s=1.0, clock=clock)
    assert t.admit("a 1") == 0
    assert t.admit("a 2") is None
    clock.t += 0.999
    assert t.admit("a 3") is None
    clock.t += 0.002
    assert t.admit("a 4") == 2


def test_memory_is_bounded() -> None:
    t = RefusalThrottle(max_kinds=8, clock=FakeClock())
    for k in range(100):
        t.admit(f"kind {'x' * k}")
    assert len(t) == 8
