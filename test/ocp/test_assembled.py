"""IPOPT's functions assembled from one node's derivatives (``ff_planner.ocp.assembled``) equal
the expanded NLP's (CasADi's own derivatives of the whole NLP inlined), value for value and
nonzero for nonzero, on every transcription and Hessian variant the cacheless_planner uses; a
transcription that is not of the assumed form is refused."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ff_planner.errors import SettingsError
from ff_planner.ocp.assembled import TranscriptionForm
from ff_planner.ocp.nlp import TranscribedNLP
from ff_planner.ocp.nlp_cache import NLP_FUNCTIONS
from ff_planner.transcription import get_transcription
from ff_planner.transcription.base import Transcription
from ff_planner.transcription.trapezoidal import Trapezoidal

NODES = 7
TOL = 1e-12
"""Relative to the largest entry: the two forms sum the same terms in another order."""


def _functions(nlp: TranscribedNLP) -> dict[str, ca.Function]:
    return {n: nlp.solver.get_function(n) for n in NLP_FUNCTIONS}


def _outputs(f: ca.Function, args: list) -> list[np.ndarray]:
    out = f(*args)
    out = out if isinstance(out, (list, tuple)) else [out]
    return [ca.DM(v).full() for v in out]


CASES = [
    ("chebyshev_lobatto", "bolza", 0.0, "exact", "pairs"),
    ("chebyshev_lobatto", "bolza", 0.0, "exact", "smooth_min"),
    ("trapezoidal", "min_torque", 0.0, "exact", "smooth_min"),
    ("trapezoidal", "bolza", 0.0, "gauss_newton", "pairs"),
    ("hp_radau", "bolza", 1e-5, "exact", "pairs"),
    ("chebyshev_lobatto", "bolza", 1e-4, "objective", "pairs"),
]


@pytest.mark.parametrize(("method", "objective", "smoothing", "hessian", "rows"), CASES)
def test_the_assembled_functions_equal_the_expanded_ones(cacheless_planner, cacheless_prepared, method, objective, smoothing, hessian, rows) -> None:
    def build(assembly: str) -> TranscribedNLP:
        return TranscribedNLP(
            cacheless_planner.problem, get_transcription(method, NODES), objective, tol=1e-6, max_iter=50, smoothing=smoothing,
            clearance_hessian=hessian, clearance_rows=rows, assembly=assembly,
        )  # fmt: skip

    nodes, expanded = build("nodes"), build("expanded")
    fa, fe = _functions(nodes), _functions(expanded)
    params = np.concatenate([cacheless_prepared.p_target, cacheless_prepared.kappa, [cacheless_prepared.margin]])
    lbw, ubw, _, _ = expanded.bounds_arrays(cacheless_prepared.bounds)
    rng = np.random.default_rng(3)
    lo, hi = np.where(np.isfinite(lbw), lbw, -2.0), np.where(np.isfinite(ubw), ubw, 2.0)
    for _ in range(2):
        w = lo + (hi - lo) * rng.random(lbw.size)
        w[-1] = 3.0 + 6.0 * rng.random()
        lam_g = rng.normal(size=expanded.ng)
        for name in NLP_FUNCTIONS:
            args = [w, params] + ([0.8, lam_g] if name == "nlp_hess_l" else [])
            for a, e in zip(_outputs(fa[name], args), _outputs(fe[name], args), strict=True):
                assert a.shape == e.shape
                assert np.max(np.abs(a - e)) <= TOL * (1.0 + np.max(np.abs(e))), name
    # every structural nonzero of the expanded functions is one of the assembled ones
    for name in ("nlp_jac_g", "nlp_hess_l"):
        out = fe[name].n_out() - 1
        e_nz = set(zip(*fe[name].sparsity_out(out).get_triplet(), strict=True))
        a_nz = set(zip(*fa[name].sparsity_out(out).get_triplet(), strict=True))
        assert e_nz <= a_nz, name


def test_an_assembled_nlp_solves_to_the_expanded_ones_optimum(cacheless_planner, cacheless_prepared) -> None:
    sols = []
    for assembly in ("nodes", "expanded"):
        nlp = TranscribedNLP(cacheless_planner.problem, Trapezoidal(NODES), "min_torque", tol=1e-6, max_iter=200, assembly=assembly)
        X0 = cacheless_planner.coasting_guess(cacheless_prepared.x0, cacheless_prepared.p_target, nlp.transcription.tau, 6.0)
        prep = cacheless_prepared
        sols.append(nlp.solve(prep.bounds, prep.p_target, prep.kappa, prep.margin, X0, np.zeros((nlp.nu, nlp.N)), 6.0))
    a, e = sols
    assert a.success and e.success
    assert a.tf == pytest.approx(e.tf, rel=1e-6)
    assert a.objective == pytest.approx(e.objective, rel=1e-6)
    np.testing.assert_allclose(a.X, e.X, atol=1e-5)


class _Squared(Transcription):
    """A made-up transcription whose defects are not linear in t_f F (t_f^2 F)."""

    name = "squared"

    @property
    def tau(self) -> np.ndarray:
        return np.linspace(0.0, 1.0, self.nodes)

    def defects(self, X, F, tf):
        return X[:, 1:] - X[:, :-1] - tf * tf * F[:, 1:]

    def integral(self, g, tf):
        return tf * ca.sum2(g) / self.nodes

    def interpolation_matrix(self, tau_query):
        return np.zeros((len(tau_query), self.nodes))


def test_a_transcription_not_of_the_assumed_form_is_refused() -> None:
    TranscriptionForm.of(Trapezoidal(5), 3)  # the right form passes
    with pytest.raises(SettingsError, match="cannot be assembled node by node"):
        TranscriptionForm.of(_Squared(5), 3)


def test_an_unknown_assembly_is_refused(cacheless_planner) -> None:
    from ff_planner.errors import RequestError

    with pytest.raises(RequestError, match="assembly must be one of"):
        TranscribedNLP(cacheless_planner.problem, Trapezoidal(NODES), "min_torque", tol=1e-6, max_iter=5, assembly="magic")
