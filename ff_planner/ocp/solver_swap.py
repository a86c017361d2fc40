"""An IPOPT solver replaced, between solves, by an equal one on compiled node functions.

Compiling one chaser's node functions takes 10-45 s the first time (``ff_planner.ocp.node_code``);
an NLP does not wait for it. It solves in CasADi's virtual machine at once, a background thread
compiles and builds the same NLP on the compiled functions, and the owner takes that solver at
its next solve (``take``). Both give the same values (the generated C does the virtual machine's
operations in its order), so a swap between two solves changes their speed, not their iterates.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import casadi as ca

__all__ = ["CompiledLater"]


class CompiledLater:
    """A solver being made in the background, handed over once (``take``)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._ready: ca.Function | None = None
        self._thread: threading.Thread | None = None

    def start(self, make: Callable[[], ca.Function | None], name: str, on_build: Callable[[str], None] | None) -> None:
        """Run ``make`` (compile, then build the solver; None: nothing compiled) in a daemon
        thread; an error is reported through ``on_build`` and leaves the old solver in use."""

        def work() -> None:
            try:
                solver = make()
            except Exception as exc:  # noqa: BLE001 - the virtual machine keeps working; say why
                if on_build is not None:
                    on_build(f"  compiling the node functions of {name} failed ({exc}); they stay in the virtual machine")
                return
            with self._lock:
                self._ready = solver

        self._thread = threading.Thread(target=work, name=f"compile-{name}", daemon=True)
        self._thread.start()

    def take(self) -> ca.Function | None:
        """The compiled solver if it is ready and not taken yet, else None."""
        with self._lock:
            solver, self._ready = self._ready, None
            return solver

    def wait(self, timeout_s: float | None = None) -> None:
        """Wait for the background work (if any) to end."""
        if self._thread is not None:
            self._thread.join(timeout_s)
