"""The on-disk NLP cache: a loaded NLP solves exactly like the built one, keys separate what
differs, damaged or foreign entries are refused and rebuilt, the folder stays under its limit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ff_planner.errors import UsageError
from ff_planner.ocp.nlp import TranscribedNLP
from ff_planner.ocp.nlp_cache import _ROOT_MODULES, MANIFEST, NLP_FUNCTIONS, CacheMiss, NLPCache, _module_closure, nlp_fingerprint, source_version
from ff_planner.planner import Planner
from ff_planner.transcription import get_transcription

NODES = 6


@pytest.fixture(scope="module")
def planner(cacheless_planner: Planner) -> Planner:
    return cacheless_planner


@pytest.fixture(scope="module")
def prepared(cacheless_prepared):
    return cacheless_prepared


def _fingerprint(planner: Planner, **nlp: object) -> dict:
    key = {"method": "trapezoidal", "nodes": NODES, "objective": "min_torque", "clearance_hessian": "exact"}
    key.update(nlp)
    return nlp_fingerprint(planner.chaser.fingerprint(), key)


def _nlp(planner: Planner, cache: NLPCache | None, fingerprint: dict | None, clearance_hessian: str = "exact") -> TranscribedNLP:
    return TranscribedNLP(
        planner.problem,
        get_transcription("trapezoidal", NODES),
        "min_torque",
        tol=1e-4,
        max_iter=200,
        clearance_hessian=clearance_hessian,
        cache=cache,
        fingerprint=fingerprint,
    )


def _solve(nlp: TranscribedNLP, prep, planner: Planner):
    tf0 = 7.0
    X0 = planner.coasting_guess(prep.x0, prep.p_target, nlp.transcription.tau, tf0)
    U0 = np.zeros((nlp.nu, nlp.N))
    return nlp.solve(prep.bounds, prep.p_target, prep.kappa, prep.margin, X0, U0, tf0)


@pytest.mark.parametrize("clearance_hessian", ["exact", "gauss_newton"])
@pytest.mark.slow
def test_a_loaded_nlp_solves_exactly_like_the_one_it_was_stored_from(planner, prepared, tmp_path, clearance_hessian) -> None:
    cache = NLPCache(tmp_path)
    fp = _fingerprint(planner, clearance_hessian=clearance_hessian)
    built = _nlp(planner, cache, fp, clearance_hessian)
    assert built.source == "built+stored"
    assert sorted(p.name for p in cache.directory(fp).iterdir()) == sorted([MANIFEST] + [f"{n}.casadi" for n in NLP_FUNCTIONS])
    loaded = _nlp(planner, cache, fp, clearance_hessian)
    assert loaded.source == "loaded"
    a, b = _solve(built, prepared, planner), _solve(loaded, prepared, planner)
    assert a.success and b.success
    assert a.iterations == b.iterations
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.U, b.U)
    assert a.tf == b.tf
    # and what IPOPT is given is the same function: the loaded Hessian equals the built one
    rng = np.random.default_rng(1)
    h_built, h_loaded = built.solver.get_function("nlp_hess_l"), loaded.solver.get_function("nlp_hess_l")
    args = [rng.normal(size=h_built.size1_in(i)) for i in range(h_built.n_in())]
    np.testing.assert_array_equal(h_built(*args).full(), h_loaded(*args).full())


def test_the_key_separates_what_the_functions_depend_on(planner, planar_chaser) -> None:
    cache = NLPCache(Path("/nonexistent"))
    base = cache.key(_fingerprint(planner))
    assert cache.key(_fingerprint(planner)) == base
    assert cache.key(_fingerprint(planner, nodes=NODES + 1)) != base
    assert cache.key(_fingerprint(planner, clearance_hessian="gauss_newton")) != base
    other = dict(planar_chaser.fingerprint(), grasp_frame="elsewhere")
    assert cache.key(nlp_fingerprint(other, {"method": "trapezoidal", "nodes": NODES})) != cache.key(
        nlp_fingerprint(planar_chaser.fingerprint(), {"method": "trapezoidal", "nodes": NODES})
    )


def test_the_source_version_covers_the_modules_an_nlp_is_built_from_and_not_the_node() -> None:
    package = Path(__file__).resolve().parents[2] / "ff_planner"
    files = {str(p.relative_to(package)) for p in _module_closure(package, _ROOT_MODULES)}
    for needed in (
        "ocp/nlp.py",
        "ocp/problem.py",
        "ocp/collision.py",
        "transcription/hp_radau.py",
        "transcription/chebyshev_lobatto.py",
        "model/symbolic.py",
        "target.py",
    ):
        assert needed in files
    for unrelated in ("ros/node.py", "cli.py", "bench.py", "service.py", "verify.py"):
        assert unrelated not in files
    assert len(source_version()) == 64


def test_the_imports_are_read_as_python_reads_them() -> None:
    """``_imported`` (a regular expression, for speed) finds what ``ast`` finds: the same
    closures for the NLPs, the compiled stage, the node and the CLI, and the forms of import."""
    import ast

    from ff_planner.ocp.nlp_cache import _imported

    package = Path(__file__).resolve().parents[2] / "ff_planner"

    def by_ast(text: str) -> list[str]:
        names: list[str] = []
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names += [a.name for a in node.names]
        return names

    for roots in (_ROOT_MODULES, ("ff_planner.ocp.compiled",), ("ff_planner.ros.node",), ("ff_planner.cli",)):
        assert _module_closure(package, roots) == _module_closure(package, roots, by_ast), roots
    text = "from ff_planner.ocp import (\n    nlp,  # a comment\n    shooting as sh,\n)\n    import ff_planner.target\nfrom numpy import x\n"
    assert _imported(text) == ["ff_planner.ocp", "ff_planner.ocp.nlp", "ff_planner.ocp.shooting", "ff_planner.target"]


def test_the_compiled_stage_key_covers_the_stage_and_the_model_and_not_the_collocation() -> None:
    """The compiled RK4 stage is loaded by a key, without deriving it: the key must change with
    the stage's code, the dynamics and the model, and only with them."""
    package = Path(__file__).resolve().parents[2] / "ff_planner"
    files = {str(p.relative_to(package)) for p in _module_closure(package, ("ff_planner.ocp.compiled",))}
    for needed in ("ocp/compiled.py", "ocp/shooting.py", "ocp/problem.py", "model/symbolic.py"):
        assert needed in files
    for unrelated in ("transcription/chebyshev_lobatto.py", "ros/node.py", "cli.py"):
        assert unrelated not in files
    assert source_version(("ff_planner.ocp.compiled",)) != source_version()


@pytest.mark.slow
def test_a_damaged_entry_is_reported_discarded_and_rebuilt(planner, tmp_path) -> None:
    said: list[str] = []
    cache = NLPCache(tmp_path, progress=said.append)
    fp = _fingerprint(planner)
    _nlp(planner, cache, fp)
    directory = cache.directory(fp)
    hess = directory / "nlp_hess_l.casadi"
    hess.write_bytes(hess.read_bytes()[:1000])  # truncated: a disk that filled up
    again = _nlp(planner, cache, fp)
    assert again.source == "built+stored"
    assert any("could not be loaded" in s and "rebuilt" in s for s in said), said
    assert _nlp(planner, cache, fp).source == "loaded"  # the rebuilt entry is good


@pytest.mark.slow
def test_an_entry_of_another_nlp_or_with_wrong_sizes_is_refused(planner, tmp_path) -> None:
    cache = NLPCache(tmp_path)
    fp = _fingerprint(planner)
    nlp = _nlp(planner, cache, fp)
    sizes = {"nx": nlp.nx * nlp.N + nlp.nu * nlp.N + 1, "np": planner.problem.n_target + 4, "ng": nlp.ng}
    assert set(cache.load(fp, sizes)) == set(NLP_FUNCTIONS)
    with pytest.raises(CacheMiss, match="nlp_g has inputs"):
        cache.load(fp, dict(sizes, ng=nlp.ng + 1))
    assert not cache.directory(fp).exists()  # refused entries are deleted
    _nlp(planner, cache, fp)
    manifest = cache.directory(fp) / MANIFEST
    data = json.loads(manifest.read_text())
    data["fingerprint"]["nlp"]["nodes"] = 99
    manifest.write_text(json.dumps(data))
    with pytest.raises(CacheMiss, match="another NLP"):
        cache.load(fp, sizes)
    with pytest.raises(CacheMiss, match="no entry"):
        cache.load(fp, sizes)


def test_an_unwritable_cache_builds_without_storing(planner, tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    said: list[str] = []
    nlp = _nlp(planner, NLPCache(blocker / "nlp", progress=said.append), _fingerprint(planner))
    assert nlp.source == "built"
    assert any("cannot write" in s for s in said), said


def test_the_folder_is_pruned_least_recently_used_first(tmp_path) -> None:
    import os

    cache = NLPCache(tmp_path, max_bytes=2500)
    for i, name in enumerate(["old", "used", "new"]):
        d = tmp_path / name
        d.mkdir()
        (d / "blob").write_bytes(b"x" * 1000)
        (d / MANIFEST).write_text("{}")
        os.utime(d / MANIFEST, (1000 + i, 1000 + i))
    os.utime(tmp_path / "used" / MANIFEST, (2000, 2000))  # loaded recently
    deleted = cache.prune(keep=tmp_path / "new")
    assert deleted == [tmp_path / "old"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new", "used"]


@pytest.mark.parametrize("value", ["abc", "-1", "nan", "inf"])
def test_a_bad_size_limit_in_the_environment_is_refused_with_the_reason(monkeypatch, value) -> None:
    monkeypatch.setenv("FF_PLANNER_NLP_CACHE_MAX_GB", value)
    with pytest.raises(UsageError, match="FF_PLANNER_NLP_CACHE_MAX_GB"):
        NLPCache(Path("/nonexistent"))


def test_the_planner_takes_its_cache_from_the_environment(planar_chaser, monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("FF_PLANNER_NLP_CACHE_DIR", str(tmp_path / "here"))
    assert Planner(planar_chaser).nlp_cache.root == tmp_path / "here"
    monkeypatch.setenv("FF_PLANNER_NLP_CACHE", "off")
    assert Planner(planar_chaser).nlp_cache is None
    assert Planner(planar_chaser, nlp_cache=NLPCache(tmp_path)).nlp_cache.root == tmp_path
