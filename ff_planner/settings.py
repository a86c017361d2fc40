"""The planner's own numbers (transcription, node counts, solver tolerances), as opposed to the
problem's (``ff_planner.request``). Every field is structural: it changes the NLPs, which are
built once per distinct ``NLPKey`` and cached (``ff_planner.planner``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

from ff_planner.errors import UsageError
from ff_planner.ocp.nlp import CLEARANCE_HESSIANS, CLEARANCE_ROWS, ClearanceHessian, ClearanceRows, Objective
from ff_planner.transcription import METHODS, Method

__all__ = [
    "PlannerSettings",
    "NLPKey",
    "METHODS",
    "Method",
    "MIN_NODES",
    "MAX_STEP1_WORKERS",
    "SHOOTING_FALLBACK_NODES",
    "ClearanceHessian",
    "CLEARANCE_HESSIANS",
    "ClearanceRows",
    "CLEARANCE_ROWS",
    "STRETCH_CLEARANCE_ROWS",
    "STRETCH_NODES",
    "STRETCH_MU_STRATEGY",
]

MIN_NODES = 4
MAX_STEP1_WORKERS = 8
"""At most this many step-1 starts run at the same time (``PlannerSettings.step1_workers``)."""
SHOOTING_FALLBACK_NODES = 30
"""Nodes of the paper's Chebyshev-Lobatto step 2 that takes over when the shooting method's SQP
does not converge (``PlannerSettings.fallback_key``)."""
STRETCH_CLEARANCE_ROWS: ClearanceRows = "smooth_min"
"""The clearance rows of a stretched approach's step 2 (``ff_planner.window``: a 55-72 s
approach to the grasp point's next pass): one smooth minimum per node instead of one row per
sphere pair. Measured on the node's own 8 stretched cases (its plan files, measured chaser,
t_f 55-72 s, re-planned cold): 27-79 step-2 iterations, 2.4-4.9 s for the whole plan (median
4.4 s), against 46-167 and 3.6-9.8 s (median 6.7 s) with the pair rows; the same contact
(t_f equal to 1 ms), the same peak torques, every plan verified by coal's pair distances. Short
approaches keep the pair rows (``PlannerSettings.clearance_rows``: the paper's constraints)."""
STRETCH_MU_STRATEGY = "monotone"
"""IPOPT's barrier update in a stretched approach's step 2, whose between-node bounds are
deferred (``NLPKey.deferred_rows``). Without those rows the adaptive update sent the barrier
parameter up to 1e4 on some of them (241 iterations, restorations) where the monotone one
converges steadily. Measured on fourteen recorded stretched step 2s of the node (24 nodes, the
same guesses, 2026-12-24; docs/core_study.md "Eighth step"): deferred and monotone 43-97
iterations, 0.45-1.5 s; deferred and adaptive 30-241, 0.42-6.2 s; with the rows and adaptive
(before) 27-90, 0.68-4.0 s; the same optimum in all (J to 1e-6)."""
STRETCH_NODES = 24
"""At most this many Chebyshev-Lobatto nodes in a stretched approach's step 2 (the settings'
``nodes`` when fewer). A 55-72 s approach moves slowly and smoothly, and the dense KKT of a
global polynomial costs ~N^3. On the five recorded step 2s of the node's action at D = 3 s
(2026-12-24, compiled node functions), from the same guesses: 24 nodes ran 40-90 iterations in
1.0-2.4 s against 30 nodes' 49-110 in 1.9-5.0 s, with the same optimum (J 0.0169, t_f 0.03 s
apart). The plan is verified (and refined, as any) like every other."""


class NLPKey(NamedTuple):
    """What makes one NLP: transcription, nodes, objective and the IPOPT options baked in."""

    method: str
    nodes: int
    objective: Objective
    tol: float
    max_iter: int
    verbose: bool
    smoothing: float = 0.0
    """Weight eps of the control-rate penalty eps int |du/dt|^2 dt added to the objective."""
    clearance_hessian: str = "exact"
    clearance_rows: str = "pairs"
    deferred_rows: bool = False
    """The between-node bounds checked after the solve, rows only when crossed
    (``ff_planner.ocp.deferred_rows``): a stretched approach's step 2 (``stretch_key``)."""
    mu_strategy: str = "adaptive"
    """IPOPT's barrier update (``MU_STRATEGIES``); ``monotone`` for a stretched approach's step 2."""


@dataclass(frozen=True)
class PlannerSettings:
    """Solver settings of the two-step pipeline (Jankovic & Kirchner, section 4).

    Attributes:
        method: step-2 transcription (``METHODS``); step 1 is always trapezoidal.
        nodes: step-2 nodes.
        step1_nodes: step-1 nodes.
        step1_tol, step2_tol: IPOPT tolerances of the steps.
        step1_max_iter, step2_max_iter: IPOPT iteration limits.
        verbose: print IPOPT's iteration log.
        control_smoothing: step 2's weight eps of eps int |du/dt|^2 dt, in 1/(N m)^2 s
            units of the Bolza objective (0: off, the paper's objective). A small eps favours,
            among near-equal optima, smooth torques: ``hp_radau`` finds solutions whose
            torques alternate from node to node on rate-limited arcs and that do not
            re-simulate; 1e-5 damps that (measured in ``ff_planner.transcription.hp_radau``).
        clearance_hessian: ``CLEARANCE_HESSIANS``; both steps.
        clearance_rows: step 2's ``CLEARANCE_ROWS``: one NLP row per sphere pair (the default),
            or one per node, their smooth minimum (conservative: it keeps the same pairs apart
            with up to ln(n) / beta to spare). A stretched approach's step 2 has
            ``STRETCH_CLEARANCE_ROWS`` whatever this says (``stretch_key``).
        step1_clearance_rows: step 1's. The smooth minimum by default: step 1 is only step 2's
            starting guess, and with one clearance row per node instead of 85 its iterations
            are several times cheaper (measured: 16 ms against 109 ms on a 20-node step 1);
            on the bundled scenarios step 2 reaches the same optima from it.
        step1_workers: step-1 starts solved at the same time, each on its own IPOPT
            instance of the one NLP (``TranscribedNLP.twin``; CasADi releases the GIL, so
            they run on separate cores). The answer is the one the starts give one after the
            other (the first in start order that converges, or that IPOPT does not call
            infeasible): a later start that finishes first waits for the earlier ones, and
            is stopped once an earlier one converges. 1: one after the other. Measured on the
            2-core development machine: two 150-iteration starts 1.75-1.9 s together against 2.8-3.0 s.
    """

    method: Method = "chebyshev_lobatto"
    nodes: int = 30
    step1_nodes: int = 20
    step1_tol: float = 1e-4
    step2_tol: float = 1e-6
    step1_max_iter: int = 1500
    step2_max_iter: int = 1500
    verbose: bool = False
    control_smoothing: float = 0.0
    clearance_hessian: ClearanceHessian = "exact"
    clearance_rows: ClearanceRows = "pairs"
    step1_clearance_rows: ClearanceRows = "smooth_min"
    step1_workers: int = 2

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise UsageError(f"method must be one of {list(METHODS)}, got {self.method!r}")
        for name in ("nodes", "step1_nodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < MIN_NODES:
                raise UsageError(f"{name} must be an integer >= {MIN_NODES}, got {value!r}")
        eps = self.control_smoothing
        if isinstance(eps, bool) or not isinstance(eps, int | float) or not (eps >= 0 and eps < float("inf")):
            raise UsageError(f"control_smoothing must be a finite number >= 0, got {eps!r}")
        if self.clearance_hessian not in CLEARANCE_HESSIANS:
            raise UsageError(f"clearance_hessian must be one of {list(CLEARANCE_HESSIANS)}, got {self.clearance_hessian!r}")
        workers = self.step1_workers
        if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_STEP1_WORKERS:
            raise UsageError(f"step1_workers must be an integer in [1, {MAX_STEP1_WORKERS}], got {workers!r}")
        for name in ("clearance_rows", "step1_clearance_rows"):
            if getattr(self, name) not in CLEARANCE_ROWS:
                raise UsageError(f"{name} must be one of {list(CLEARANCE_ROWS)}, got {getattr(self, name)!r}")

    @property
    def step1_key(self) -> NLPKey:
        return NLPKey(
            "trapezoidal",
            self.step1_nodes,
            "min_torque",
            self.step1_tol,
            self.step1_max_iter,
            self.verbose,
            0.0,
            self.clearance_hessian,
            self.step1_clearance_rows,
        )

    @property
    def step2_key(self) -> NLPKey:
        return NLPKey(
            self.method,
            self.nodes,
            "bolza",
            self.step2_tol,
            self.step2_max_iter,
            self.verbose,
            float(self.control_smoothing),
            self.clearance_hessian,
            self.clearance_rows,
        )

    def fallback_key(self, nodes: int | None = None) -> NLPKey | None:
        """The step 2 that takes over from the same step-1 solution when this one does not
        converge: for ``shooting`` (whose Gauss-Newton SQP stalls on some captures, measured in
        docs/core_study.md) the paper's method, Chebyshev-Lobatto on at least
        ``SHOOTING_FALLBACK_NODES`` nodes (``nodes``: the shooting knots of a refinement round)
        with one clearance row per sphere pair; for the other methods none."""
        if self.method != "shooting":
            return None
        n = max(SHOOTING_FALLBACK_NODES, nodes or 0)
        return self.step2_key._replace(method="chebyshev_lobatto", nodes=n, clearance_rows="pairs")

    def step2_key_for(self, nodes: int | None = None, *, stretched: bool = False) -> NLPKey:
        """Step 2's key on ``nodes`` nodes (None: the settings'); ``stretched``: a stretched
        approach's (``ff_planner.window``), with one smooth-minimum clearance row per node
        (``STRETCH_CLEARANCE_ROWS``), the between-node bounds deferred (``NLPKey.deferred_rows``)
        and IPOPT's monotone barrier update (``STRETCH_MU_STRATEGY``).
        The shooting method keeps the settings' rows: its NLP compiles a stage per key (about a
        minute), and the CLI already gives it one smooth minimum per knot."""
        key = self.step2_key if nodes is None else self.step2_key._replace(nodes=nodes)
        if stretched and self.method != "shooting":
            key = key._replace(clearance_rows=STRETCH_CLEARANCE_ROWS, deferred_rows=True, mu_strategy=STRETCH_MU_STRATEGY)
        return key

    @property
    def stretch_nodes(self) -> int:
        """Step-2 nodes of a stretched approach: ``STRETCH_NODES``, or ``nodes`` if fewer (the
        shooting method keeps its own knots, as it keeps its rows)."""
        return self.nodes if self.method == "shooting" else min(self.nodes, STRETCH_NODES)

    @property
    def stretch_key(self) -> NLPKey:
        """Step 2 of a stretched approach (``ff_planner.window``): ``stretch_nodes`` nodes, one
        smooth-minimum clearance row per node (``STRETCH_CLEARANCE_ROWS``) and the between-node
        bounds deferred (``NLPKey.deferred_rows``)."""
        return self.step2_key_for(nodes=self.stretch_nodes, stretched=True)

    @property
    def keys(self) -> tuple[NLPKey, ...]:
        """The NLPs these settings plan with: step 1, step 2 and step 2's fallback (if any)."""
        fallback = self.fallback_key()
        return (self.step1_key, self.step2_key) + ((fallback,) if fallback is not None else ())

    def changed_fields(self, other: PlannerSettings) -> list[str]:
        """Names of the fields whose values differ between ``self`` and ``other``."""
        return [f.name for f in dataclasses.fields(self) if getattr(self, f.name) != getattr(other, f.name)]
