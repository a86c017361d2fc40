"""One node's functions compiled to C (``ff_planner.ocp.node_code``): the same values as in
CasADi's virtual machine; an NLP solves in the virtual machine at once and on the compiled
functions after the background build, to the same iterates; a set recorded under its recipe is
found again without deriving it; what cannot be compiled stays in the virtual machine and says why."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ff_planner.ocp import nlp as nlp_module
from ff_planner.ocp import node_code
from ff_planner.ocp.assembled import compiled_nodes, node_functions, recalled_nodes
from ff_planner.ocp.nlp import TranscribedNLP
from ff_planner.paths import c_compiler
from ff_planner.transcription.trapezoidal import Trapezoidal

pytestmark = pytest.mark.skipif(c_compiler() is None, reason="needs a C compiler")


def _random_args(f: ca.Function, rng: np.random.Generator) -> list[np.ndarray]:
    return [rng.normal(size=f.sparsity_in(i).shape) for i in range(f.n_in())]


@pytest.mark.slow
def test_compiled_node_functions_give_the_virtual_machines_values(cacheless_planner, tmp_path, monkeypatch) -> None:
    nodes = node_functions(cacheless_planner.problem, "min_torque", clearance_hessian="objective", clearance_rows="smooth_min")
    said: list[str] = []
    done = compiled_nodes(nodes, tmp_path, said.append)
    assert done is not None
    assert sorted(p.name.split("_")[0] + "_" + p.name.split("_")[1] for p in tmp_path.glob("*.so")) == ["node_hess", "node_jac", "node_values"]
    assert any(line.startswith("  compiled node_jac") for line in said), said
    rng = np.random.default_rng(5)
    for vm, c in zip(nodes.as_tuple(), done.as_tuple(), strict=True):
        assert c.class_name() != vm.class_name()  # an external, not the SX function
        args = _random_args(vm, rng)
        for a, b in zip(vm.call(args), c.call(args), strict=True):
            np.testing.assert_array_equal(ca.DM(a).full(), ca.DM(b).full())
    # a second time: loaded, not compiled again
    said.clear()
    assert compiled_nodes(nodes, tmp_path, said.append, build=False) is not None
    assert said == []
    # recorded under their recipe: found again without deriving anything, with the same values
    parts = cacheless_planner.chaser.fingerprint()
    recipe = node_code.node_recipe(parts, "min_torque", "objective", "smooth_min")
    assert recipe != node_code.node_recipe(parts, "bolza", "objective", "smooth_min")
    assert recalled_nodes(tmp_path, recipe) is None  # not recorded yet
    assert compiled_nodes(nodes, tmp_path, build=False, recipe=recipe) is not None
    back = recalled_nodes(tmp_path, recipe)
    assert back is not None
    for vm, c in zip(nodes.as_tuple(), back.as_tuple(), strict=True):
        args = _random_args(vm, rng)
        for a, b in zip(vm.call(args), c.call(args), strict=True):
            np.testing.assert_array_equal(ca.DM(a).full(), ca.DM(b).full())
    assert recalled_nodes(tmp_path, node_code.node_recipe(parts, "bolza", "objective", "smooth_min")) is None
    lib = next(tmp_path.glob("node_jac_*.so"))
    lib.rename(tmp_path / "elsewhere")
    assert recalled_nodes(tmp_path, recipe) is None  # a library is missing
    (tmp_path / "elsewhere").rename(lib)
    record = tmp_path / f"recipe_{recipe}.json"
    record.write_text("{ damaged")
    assert recalled_nodes(tmp_path, recipe) is None and not record.exists()  # removed, not trusted
    # a function that can never be compiled (here: the largest, over a lowered size limit) does
    # not hold back the others: they are taken at once, it stays in the VM
    sizes = [f.n_instructions() for f in nodes.as_tuple()]
    big = sizes.index(max(sizes))
    assert sorted(sizes)[-2] < sizes[big]
    monkeypatch.setattr(node_code, "MAX_INSTRUCTIONS", sizes[big] - 1)
    part = compiled_nodes(nodes, tmp_path, build=False)
    assert part is not None
    for i, (vm, c) in enumerate(zip(nodes.as_tuple(), part.as_tuple(), strict=True)):
        assert (c is vm) if i == big else (c.class_name() != vm.class_name())


@pytest.mark.slow
def test_an_nlp_swaps_to_the_compiled_functions_with_the_same_iterates(cacheless_planner, cacheless_prepared, tmp_path, monkeypatch) -> None:
    prep = cacheless_prepared

    def solve(nlp: TranscribedNLP):
        X0 = cacheless_planner.coasting_guess(prep.x0, prep.p_target, nlp.transcription.tau, 6.0)
        return nlp.solve(prep.bounds, prep.p_target, prep.kappa, prep.margin, X0, np.zeros((nlp.nu, nlp.N)), 6.0)

    make = dict(tol=1e-6, max_iter=100, clearance_hessian="objective", clearance_rows="smooth_min")
    vm = TranscribedNLP(cacheless_planner.problem, Trapezoidal(7), "min_torque", **make)
    later = TranscribedNLP(cacheless_planner.problem, Trapezoidal(7), "min_torque", compile_dir=tmp_path, **make)
    assert not vm.compiled and not later.compiled  # nothing compiled yet: it starts in the VM
    twin = later.twin()  # made before the compilation ended (as step 1's side-by-side starts)
    assert later.wait_compiled(120.0)
    a, b = solve(vm), solve(later)
    assert a.iterations == b.iterations and a.objective == b.objective
    np.testing.assert_array_equal(a.X, b.X)
    assert not twin.compiled
    c = solve(twin)  # takes the compiled functions its NLP has taken
    assert twin.compiled and c.iterations == a.iterations
    np.testing.assert_array_equal(c.X, a.X)
    again = TranscribedNLP(cacheless_planner.problem, Trapezoidal(7), "min_torque", compile_dir=tmp_path, **make)
    assert again.compiled  # the libraries were there: compiled from the start
    # with a recipe the libraries are recorded, and a later NLP derives nothing
    recipe = node_code.node_recipe(cacheless_planner.chaser.fingerprint(), "min_torque", "objective", "smooth_min")
    TranscribedNLP(cacheless_planner.problem, Trapezoidal(7), "min_torque", compile_dir=tmp_path, node_recipe=recipe, **make)

    def derive(*_args, **_kwargs):
        raise AssertionError("derived")

    monkeypatch.setattr(nlp_module, "node_functions", derive)
    recalled = TranscribedNLP(cacheless_planner.problem, Trapezoidal(7), "min_torque", compile_dir=tmp_path, node_recipe=recipe, **make)
    assert recalled.compiled
    d = solve(recalled)
    assert d.iterations == a.iterations
    np.testing.assert_array_equal(d.X, a.X)


def test_what_cannot_be_compiled_stays_in_the_virtual_machine_and_says_why(cacheless_planner, tmp_path, monkeypatch) -> None:
    nodes = node_functions(cacheless_planner.problem, "min_torque", clearance_hessian="objective", clearance_rows="smooth_min")
    said: list[str] = []
    monkeypatch.setattr(node_code, "MAX_INSTRUCTIONS", 10)
    assert node_code.compiled(nodes.jacobian, tmp_path, said.append) is None
    assert "instructions (over 10): not compiled" in said[-1]
    monkeypatch.setattr(node_code, "MAX_INSTRUCTIONS", 10**9)
    monkeypatch.setenv("CC", "/nonexistent/cc")
    assert node_code.compiled(nodes.values, tmp_path, said.append) is None
    assert "no C compiler" in said[-1]
    assert list(tmp_path.iterdir()) == []


def test_the_switch_and_a_disabled_cache_keep_the_virtual_machine(monkeypatch) -> None:
    monkeypatch.delenv(node_code.ENV_SWITCH, raising=False)
    assert node_code.code_dir(True) is not None
    assert node_code.code_dir(False) is None
    monkeypatch.setenv(node_code.ENV_SWITCH, "off")
    assert node_code.code_dir(True) is None


def test_a_compilation_under_way_elsewhere_is_waited_for_not_repeated(cacheless_planner, tmp_path) -> None:
    import threading

    nodes = node_functions(cacheless_planner.problem, "min_torque", clearance_hessian="objective", clearance_rows="smooth_min")
    lib = tmp_path / "node_values_x.so"
    lock = lib.with_suffix(".lock")
    lock.touch()  # another process compiles it
    result: list[str | None] = []
    waiter = threading.Thread(target=lambda: result.append(node_code._build(nodes.values, "gcc", lib)))
    waiter.start()
    waiter.join(1.5)
    assert waiter.is_alive()  # still waiting for the other compilation
    assert not list(tmp_path.glob("*.casadi"))  # and it did not start its own
    lib.write_bytes(b"")  # the other process finished
    lock.unlink()
    waiter.join(5.0)
    assert result == [None]
