"""Between-node bounds checked after the solve (``ff_planner.ocp.deferred_rows``): the rows a
deferred NLP leaves out are the full NLP's, a solution that crosses one is answered by the NLP
with the rows, and one that does not skips them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ff_planner.ocp.deferred_rows import DEFERRED_BLOCKS, BetweenNodeRows
from ff_planner.ocp.nlp import TranscribedNLP
from ff_planner.transcription import get_transcription

NODES = 8


@pytest.fixture(scope="module")
def pair(cacheless_planner):
    """A deferred and a full 8-node Chebyshev-Lobatto step 2 of the paper's S/C capture."""
    tr = get_transcription("chebyshev_lobatto", NODES)
    make = dict(tol=1e-6, max_iter=300, clearance_rows="smooth_min")
    return (
        TranscribedNLP(cacheless_planner.problem, tr, "bolza", deferred_rows=True, **make),
        TranscribedNLP(cacheless_planner.problem, tr, "bolza", **make),
    )


@pytest.fixture(scope="module")
def step2_guess(cacheless_planner, cacheless_prepared, pair):
    """Step 2's guess from step 1 (7.7 s t_f guess, coasting), as the planner makes it."""
    prep, nlp1 = cacheless_prepared, cacheless_planner.nlp(cacheless_planner.settings.step1_key)
    X1 = cacheless_planner.coasting_guess(prep.x0, prep.p_target, nlp1.transcription.tau, 7.7)
    s1 = nlp1.solve(prep.bounds, prep.p_target, prep.kappa, prep.margin, X1, np.zeros((nlp1.nu, nlp1.N)), 7.7)
    assert s1.success
    tau = pair[0].transcription.tau
    return s1.X @ nlp1.transcription.interpolation_matrix(tau).T, s1.U @ nlp1.transcription.control_interpolation_matrix(tau).T, s1.tf


def test_the_deferred_rows_are_the_full_nlps_between_node_rows(pair) -> None:
    deferred, full = pair
    assert deferred.ng == full.ng and deferred._slices == full._slices  # bounds and labels: the full NLP's
    solved = deferred.solver.size_out("g")[0]
    left_out = sum(full._slices[b].stop - full._slices[b].start for b in DEFERRED_BLOCKS)
    assert left_out > 0 and solved == full.ng - left_out  # IPOPT sees the others only
    rng = np.random.default_rng(3)
    X, U, tf = rng.normal(size=(full.nx, NODES)), rng.normal(size=(full.nu, NODES)), 6.0
    w = full.decision_vector(X, U, tf)
    p = rng.normal(size=full.solver.size_in("p")[0])
    g = np.asarray(full.solver.get_function("nlp_g")(w, p)).ravel()
    rows = deferred._deferred
    start = full._slices[DEFERRED_BLOCKS[0]].start
    np.testing.assert_allclose(rows.values(X, U), g[start:], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(deferred.solver.get_function("nlp_g")(w, p)).ravel(), g[:start], rtol=1e-12, atol=1e-12)


def test_the_crossing_is_measured_against_the_full_bounds() -> None:
    slices = {"mid_arm": slice(4, 6), "mid_tau": slice(6, 7)}
    rows = BetweenNodeRows(np.eye(1), np.eye(1), slice(0, 2), slices)
    lbg, ubg = np.full(7, -1.0), np.full(7, 1.0)
    assert rows.violation(np.array([0.5, -1.0, 1.0]), lbg, ubg) == 0.0  # on the bounds: not crossed
    assert rows.violation(np.array([0.5, -1.25, 1.0]), lbg, ubg) == pytest.approx(0.25)
    assert rows.violation(np.array([0.5, 0.0, 1.5]), lbg, ubg) == pytest.approx(0.5)
    with pytest.raises(AssertionError, match="must be the last"):
        BetweenNodeRows.core([("defects", 0), ("mid_arm", 0), ("clearance", 0)])
    assert BetweenNodeRows.core([("defects", 0), ("mid_arm", 0), ("mid_tau", 0)]) == [("defects", 0)]


def test_a_solution_that_crosses_a_bound_between_nodes_is_the_full_nlps(pair, cacheless_prepared, step2_guess) -> None:
    """On 8 nodes over the paper's 4 s approach the solution without the rows crosses a bound
    between two nodes (measured: by 0.039); the answer is then the NLP's with the rows, from the
    same guess: the same iterates, both solves' iterations counted."""
    deferred, full = pair
    prep = cacheless_prepared
    args = (prep.bounds, prep.p_target, prep.kappa, prep.margin, *step2_guess)
    a, b = deferred.solve(*args), full.solve(*args)
    assert b.success and a.success
    assert a.resolved_with_rows > 1e-3 and b.resolved_with_rows == 0.0
    np.testing.assert_array_equal(a.X, b.X)
    assert a.tf == b.tf and a.objective == b.objective
    assert a.iterations > b.iterations  # the first solve's are in the count
    assert a.constraint_violation <= 1e-6
    twin = deferred.twin()  # a twin solves alike, on a fallback of its own (a solve is not re-entrant)
    c = twin.solve(*args)
    assert c.resolved_with_rows == a.resolved_with_rows and twin._full_nlp() is not deferred._full_nlp()
    np.testing.assert_array_equal(c.X, a.X)


def test_a_solution_within_the_bounds_between_nodes_skips_the_rows(pair, cacheless_prepared, step2_guess) -> None:
    """With the arm's rate and torque bounds out of reach nothing crosses: one solve without the
    rows, whose solution satisfies them (a KKT point of the NLP with them too; IPOPT's path differs,
    so it need not be the same local optimum: measured here J 0.099 against 0.067)."""
    deferred, full = pair
    prep = cacheless_prepared
    b = prep.bounds
    arm = slice(deferred.problem.layout.arm_s.start + deferred.nu, deferred.nx)  # the arm's rates
    lo, hi = b.x_lower.copy(), b.x_upper.copy()
    lo[arm], hi[arm] = -50.0, 50.0
    wide = dataclasses.replace(b, x_lower=lo, x_upper=hi, u_limit=b.u_limit * 100.0)
    args = (wide, prep.p_target, prep.kappa, prep.margin, *step2_guess)
    a, c = deferred.solve(*args), full.solve(*args)
    assert a.success and c.success
    assert a.resolved_with_rows == 0.0
    assert a.constraint_violation <= 1e-6  # the between-node rows included
    assert deferred._deferred.violation(deferred._deferred.values(a.X, a.U), *deferred.bounds_arrays(wide)[2:]) == 0.0


def test_a_warm_solve_starts_its_barrier_low(cacheless_planner, cacheless_prepared, step2_guess) -> None:
    """A stretched step 2 (deferred rows, monotone barrier) re-planned from its own solution: the
    warm solve starts the barrier at ``WARM_MU_INIT`` and converges in a few iterations to the same
    optimum, where a plain solve from the same point first climbs back to the barrier's 0.1."""
    from ff_planner.ocp.nlp import WARM_MU_INIT

    tr = get_transcription("chebyshev_lobatto", NODES)
    make = dict(tol=1e-6, max_iter=300, clearance_rows="smooth_min", deferred_rows=True, mu_strategy="monotone")
    nlp = TranscribedNLP(cacheless_planner.problem, tr, "bolza", **make)
    prep = cacheless_prepared
    b = prep.bounds
    rates = slice(nlp.problem.layout.arm_s.start + nlp.nu, nlp.nx)
    lo, hi = b.x_lower.copy(), b.x_upper.copy()
    lo[rates], hi[rates] = -50.0, 50.0
    wide = dataclasses.replace(b, x_lower=lo, x_upper=hi, u_limit=b.u_limit * 100.0)  # nothing crossed: one NLP
    cold = nlp.solve(wide, prep.p_target, prep.kappa, prep.margin, *step2_guess)
    assert cold.success and cold.resolved_with_rows == 0.0
    again = (wide, prep.p_target, prep.kappa, prep.margin, cold.X, cold.U, cold.tf)
    plain, warm = nlp.solve(*again), nlp.solve(*again, warm=True)
    assert plain.success and warm.success
    assert warm.iterations < plain.iterations and warm.iterations <= 20
    assert warm.objective == pytest.approx(cold.objective, rel=1e-6)
    assert nlp._warm_solver() is nlp._warm_solver() and WARM_MU_INIT < 1e-3  # made once


def test_a_same_start_warm_solve_starts_an_adaptive_barrier_low_too(cacheless_planner, cacheless_prepared, step2_guess) -> None:
    """The default step 2 (adaptive barrier, the rows in the NLP) re-planned from its own solution:
    a warm solve keeps the usual start unless the guess is for the same start (``near``), which
    starts the monotone barrier at ``WARM_MU_INIT`` and converges in fewer iterations to the same
    optimum."""
    tr = get_transcription("chebyshev_lobatto", NODES)
    nlp = TranscribedNLP(cacheless_planner.problem, tr, "bolza", tol=1e-6, max_iter=300, clearance_rows="smooth_min")
    prep = cacheless_prepared
    args = (prep.bounds, prep.p_target, prep.kappa, prep.margin)
    cold = nlp.solve(*args, *step2_guess)
    assert cold.success
    again = (*args, cold.X, cold.U, cold.tf)
    usual, near = nlp.solve(*again, warm=True), nlp.solve(*again, warm=True, near=True)
    assert usual.success and near.success
    assert nlp._warm is not None and nlp._warm[1].name().endswith("_warm")  # made by the near solve only
    assert near.iterations < usual.iterations, (near.iterations, usual.iterations)
    print(f"from its own solution: {usual.iterations} iterations (usual start), {near.iterations} (near)")
    assert near.objective == pytest.approx(cold.objective, rel=1e-5)  # IPOPT's tol 1e-6 apart
    assert near.tf == pytest.approx(cold.tf, rel=1e-4)
