"""Compiled per-stage functions (issue #23, item 1 (c)): the RK4 stage and its Jacobian as C.

Only the stage is compiled, not the NLP: ``compiled_stage`` generates C for
Phi(x, u0, u1, h, p) (``ff_planner.ocp.shooting.rk4_stage``) and for its Jacobian with respect
to (x, u0, u1, h), compiles both into one shared object with the system C compiler and loads
it with ``casadi.external``, so that CasADi calls the compiled Jacobian whenever it
differentiates a graph that calls the stage. The Jacobian with respect to the parameters p is
declared structurally zero: p holds the target's parameters and the conserved momentum, which
no NLP here differentiates (``calc_lam_p`` is off); a caller that needs dPhi/dp must not use
this function.

The shared object is cached under ``ff_planner.paths.cache_dir() / "stages"``, keyed by the
SHA-256 of what the stage is built from (``stage_fingerprint``): the chaser's fingerprint (URDF
text, root joint, grasp frame, the bridge's key), the substep count and the inner-rate output,
the CasADi version, the compiler and its flags, and the sources of the modules the stage is
derived by (``ff_planner.ocp.nlp_cache.source_version`` of this module, so of the problem and
the model too). A cached stage is loaded without deriving anything: building the symbolic
stage, its Jacobian and 6 MB of C only to hash them took 1.3 s of every launch. A first build
says how long it took through ``on_build``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca

from ff_planner.errors import EnvironmentFailure, UsageError
from ff_planner.ocp.nlp_cache import fingerprint_key, source_version
from ff_planner.ocp.problem import CaptureProblem
from ff_planner.ocp.shooting import rk4_stage
from ff_planner.paths import c_compiler, cache_dir

__all__ = ["compiled_stage", "stage_fingerprint", "COMPILER_FLAGS", "MAX_INSTRUCTIONS"]

FORMAT = "ff_planner.compiled_stage/1"
COMPILER_FLAGS = ("-O1", "-shared", "-fPIC")
MAX_INSTRUCTIONS = 1_500_000
"""Largest stage Jacobian compiled (CasADi instructions). The planar S/C chaser's, 4 RK4 steps
with the inner rates, is ~0.4 M (6 MB of C, 36-60 s to compile); the 3D 6-DoF chaser's is 4.5 M
(about 100 MB of C, far too long to compile): that needs analytical derivatives (Pinocchio's),
not generated code."""


def _stage_and_jacobian(problem: CaptureProblem, substeps: int, inner_rates: bool = False) -> tuple[ca.Function, ca.Function]:
    stage = rk4_stage(problem, substeps, inner_rates)
    ins = stage.sx_in()
    outs = stage.call(ins)
    x, u0, u1, h, p = ins
    # reverse mode (one sweep per output row): 256 k instructions against 448 k forward on the
    # planar S/C chaser with 4 RK4 steps
    v = ca.vertcat(x, u0, u1, h)
    cols = [0, x.numel(), x.numel() + u0.numel(), x.numel() + 2 * u0.numel(), v.numel()]
    dummies, blocks, names_out = [], [], []
    for name, y in zip(stage.name_out(), outs, strict=True):
        dummies.append(ca.SX.sym(f"out_{name}", y.sparsity()))
        yv = ca.vec(y)
        Jv = ca.jtimes(yv, v, ca.SX.eye(yv.numel()), True).T if yv.numel() else ca.SX(0, v.numel())
        blocks += [Jv[:, cols[i] : cols[i + 1]] for i in range(4)] + [ca.SX(yv.numel(), p.numel())]
        names_out += [f"jac_{name}_{n}" for n in stage.name_in()]
    names_in = [*stage.name_in(), *(f"out_{n}" for n in stage.name_out())]
    jac = ca.Function("jac_rk4_stage", [x, u0, u1, h, p, *dummies], blocks, names_in, names_out)
    return stage, jac


def stage_fingerprint(problem: CaptureProblem, substeps: int, inner_rates: bool, compiler: str) -> dict[str, Any]:
    """What the compiled stage of ``problem`` is built from, as JSON-able data (module text);
    its SHA-256 names the shared object."""
    return {
        "format": FORMAT,
        "casadi": ca.__version__,
        "source": source_version(("ff_planner.ocp.compiled",)),
        "chaser": problem.chaser.fingerprint(),
        "substeps": substeps,
        "inner_rates": inner_rates,
        "compiler": compiler,
        "flags": list(COMPILER_FLAGS),
    }


def compiled_stage(
    problem: CaptureProblem,
    substeps: int,
    *,
    inner_rates: bool = False,
    directory: Path | None = None,
    on_build: Callable[[str], None] | None = None,
) -> ca.Function:
    """The RK4 stage of ``problem`` with ``substeps`` steps (and its ``inner_rates`` output,
    ``shooting.rk4_stage``), compiled (module text)."""
    compiler = c_compiler()
    if compiler is None:
        raise EnvironmentFailure("compiled stage: no C compiler found (set CC or install gcc)")
    fingerprint = stage_fingerprint(problem, substeps, inner_rates, compiler)
    key = fingerprint_key(fingerprint)[:20]
    where = directory if directory is not None else cache_dir() / "stages"
    lib = where / f"rk4_stage_{key}.so"
    if not lib.exists():
        _build(problem, substeps, inner_rates, compiler, lib, on_build)
    return ca.external("rk4_stage", str(lib))


def _build(problem: CaptureProblem, substeps: int, inner_rates: bool, compiler: str, lib: Path, on_build: Callable[[str], None] | None) -> None:
    """Generate the C of the stage and its Jacobian and compile it into ``lib``."""
    t0 = time.perf_counter()
    stage, jac = _stage_and_jacobian(problem, substeps, inner_rates)
    if jac.n_instructions() > MAX_INSTRUCTIONS:
        raise UsageError(
            f"compiled stage: its Jacobian has {jac.n_instructions():,} instructions (more than {MAX_INSTRUCTIONS:,}); "
            f"the shooting method is for chasers whose stage compiles in about a minute (the planar ones here): "
            f"use chebyshev_lobatto for this one"
        )
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("rk4_stage.c", {"with_header": False})
        cg.add(stage)
        cg.add(jac)
        cg.generate(tmp + os.sep)
        source = Path(tmp, "rk4_stage.c")
        lib.parent.mkdir(parents=True, exist_ok=True)
        partial = Path(tmp, lib.name)
        command = [compiler, *COMPILER_FLAGS, "-o", str(partial), str(source), "-lm"]
        run = subprocess.run(command, capture_output=True, text=True, check=False)
        if run.returncode != 0:
            raise EnvironmentFailure(f"compiled stage: {compiler} failed ({run.returncode}): {run.stderr[-2000:]}")
        shutil.move(str(partial), lib)  # whole files only: a concurrent reader never sees half a library
        if on_build is not None:
            size = source.stat().st_size / 1e6
            on_build(f"compiled the RK4 stage ({size:.1f} MB of C) in {time.perf_counter() - t0:.1f} s: {lib}")
