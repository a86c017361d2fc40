"""Keep the solver's work memory in the process instead of returning it to the kernel each time.

IPOPT factorises its KKT system with MUMPS once or twice per iteration, and MUMPS allocates
its work arrays afresh for each factorisation (tens of MB for the paper's 30-node step 2).
With glibc's defaults, blocks that large are mmap'ed and unmapped again, and the top of the
heap is trimmed back, so every factorisation page-faults its memory in anew: on this machine
0.34-0.42 s of kernel time in a 2.9-3.3 s step 2 (paper S/C case, 53 iterations), measured
with IPOPT's timing statistics. Keeping that memory, with

  M_MMAP_THRESHOLD 32 MiB   (blocks below it come from the heap, which is reused)
  M_TRIM_THRESHOLD 1 GiB    (free memory at the top of the heap is kept up to 1 GiB)
  M_TOP_PAD        256 MiB  (the heap grows in steps of 256 MiB: fewer brk calls)

the same solve took 2.42-2.46 s with 0.03 s of kernel time (same iterates). The cost is that
the process keeps its high-water mark of freed memory (at most the trim threshold) instead of
handing it back. Set ``FF_PLANNER_MALLOC_TUNING=off`` to keep glibc's defaults.

``tune_malloc`` calls glibc's ``mallopt`` (through ctypes) once per process; elsewhere (another
C library, another OS) it does nothing and says so.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import threading

from ff_planner.paths import switched_off

__all__ = ["tune_malloc", "MALLOC_SETTINGS", "ENV_SWITCH"]

ENV_SWITCH = "FF_PLANNER_MALLOC_TUNING"
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
MALLOC_SETTINGS: dict[str, tuple[int, int]] = {
    "M_MMAP_THRESHOLD": (_M_MMAP_THRESHOLD, 32 << 20),
    "M_TRIM_THRESHOLD": (_M_TRIM_THRESHOLD, 1 << 30),
    "M_TOP_PAD": (_M_TOP_PAD, 256 << 20),
}
"""glibc ``mallopt`` parameter -> (its number, the value set), bytes."""
_lock = threading.Lock()
_result: str | None = None


def tune_malloc() -> str:
    """Apply ``MALLOC_SETTINGS`` once per process (module text); returns what happened, for the
    progress log: ``"tuned"``, ``"off (FF_PLANNER_MALLOC_TUNING)"`` or why it could not."""
    global _result
    with _lock:
        if _result is not None:
            return _result
        if switched_off(ENV_SWITCH):
            _result = f"off ({ENV_SWITCH})"
            return _result
        name = ctypes.util.find_library("c")
        try:
            libc = ctypes.CDLL(name or "libc.so.6")
            mallopt = libc.mallopt
        except (OSError, AttributeError):
            _result = "not available (no glibc mallopt)"
            return _result
        mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
        mallopt.restype = ctypes.c_int
        refused = [key for key, (param, value) in MALLOC_SETTINGS.items() if mallopt(param, value) != 1]
        _result = "tuned" if not refused else f"partly tuned (refused: {', '.join(refused)})"
        return _result
