"""Throttled reporting of refusals: one report per kind of refusal per period.

A stream of bad input (a broken estimator at 20 Hz) must not flood ``/diagnostics`` and the
log: each kind is reported at most once per ``period_s``, and the report says how many of the
same kind were suppressed since the last one. A refusal's kind is its text with the numbers
masked ("stamp is 3.2 s old" and "stamp is 4.1 s old" are one kind).
"""

from __future__ import annotations

import re
import threading
import time
from collections import OrderedDict
from collections.abc import Callable

__all__ = ["RefusalThrottle", "refusal_kind"]

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|inf", re.IGNORECASE)


def refusal_kind(text: str) -> str:
    """``text`` with every number (and nan, inf) replaced by ``#``."""
    return _NUMBER.sub("#", text)


class RefusalThrottle:
    """``admit(text)``: None if a refusal of that kind was reported less than ``period_s``
    ago (counted as suppressed), else the number suppressed since the last report (0 for the
    first). At most ``max_kinds`` kinds are remembered (the oldest reported is forgotten)."""

    def __init__(self, period_s: float = 1.0, max_kinds: int = 256, clock: Callable[[], float] = time.monotonic) -> None:
        self.period_s = period_s
        self._max_kinds = max_kinds
        self._clock = clock
        self._kinds: OrderedDict[str, tuple[float, int]] = OrderedDict()
        """kind -> (time of its last report, suppressed since)."""
        self._lock = threading.Lock()
        """The executor's callbacks and the worker both report."""

    def admit(self, text: str) -> int | None:
        with self._lock:
            return self._admit(text)

    def _admit(self, text: str) -> int | None:
        kind, now = refusal_kind(text), self._clock()
        last = self._kinds.get(kind)
        if last is not None and now - last[0] < self.period_s:
            self._kinds[kind] = (last[0], last[1] + 1)
            return None
        suppressed = last[1] if last is not None else 0
        self._kinds[kind] = (now, 0)
        self._kinds.move_to_end(kind)
        while len(self._kinds) > self._max_kinds:
            self._kinds.popitem(last=False)
        return suppressed

    def __len__(self) -> int:
        return len(self._kinds)
