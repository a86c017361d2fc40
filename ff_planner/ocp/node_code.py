"""One node's NLP functions compiled to C, cached as shared objects (issue #23, item 1 (c)).

The assembled NLP (``ff_planner.ocp.assembled``) calls a handful of per-node SX functions N
times per IPOPT callback: the Lagrangian's Hessian block, the Jacobian blocks and the node's
rows. In CasADi's virtual machine the Hessian map over 30 nodes of the planar S/C chaser takes
8.6-10 ms per call; generated as C and compiled by ``gcc -O1`` it takes 1.3-1.6 ms (measured,
docs/core_study.md "Sixth step"). These functions depend on the chaser, the objective and the
rows, not on the transcription or the node count, so a chaser needs a few of them; one
compiles in 3-22 s, once.

``compiled`` generates the C of one function, compiles it into
``<directory>/<name>_<key>.so`` and returns it as a ``casadi.external``. The key is the
SHA-256 of the function itself (its serialisation), the CasADi version, the compiler and its
flags, so an edited problem never loads old code. The compilation runs in a detached process of its
own at the lowest CPU priority (``nice -n 19``): it compiles while a node plans, and finishes
even when the process that asked for it exits first (a CLI plan). The library is written to a
temporary name and renamed into place, and a lock file makes other processes wait for it
rather than compile the same function again.
A set of node functions, all compiled, is also recorded under its recipe (``node_recipe``:
what the functions are derived from, not their serialisation), so that the next process finds
its libraries without deriving the functions at all (``recall``): 0.4-0.6 s less per NLP at
start-up on the planar chaser.
A function over ``MAX_INSTRUCTIONS`` (the 3D chaser's Hessian block, ~450 k: minutes of gcc)
or a missing or failing compiler gives ``None``: the caller keeps the virtual machine.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import casadi as ca

from ff_planner.ocp.nlp_cache import fingerprint_key, source_version
from ff_planner.paths import c_compiler, cache_dir, switched_off

__all__ = [
    "compiled",
    "compiled_library",
    "compilable",
    "load_library",
    "code_dir",
    "node_recipe",
    "remember",
    "recall",
    "COMPILER_FLAGS",
    "MAX_INSTRUCTIONS",
    "COMPILE_TIMEOUT_S",
    "ENV_SWITCH",
]

RECIPE_FORMAT = "ff_planner.node_code/1"

ENV_SWITCH = "FF_PLANNER_COMPILED_NODES"
"""``off`` keeps every node function in CasADi's virtual machine."""

COMPILER_FLAGS = ("-O1", "-shared", "-fPIC")
MAX_INSTRUCTIONS = 200_000
"""Largest node function compiled (CasADi instructions); the planar S/C chaser's largest is the
smooth-minimum Hessian block, 96 k (2.3 MB of C, 9 s of gcc)."""
COMPILE_TIMEOUT_S = 300.0
"""A compiler run that takes longer is stopped and the function stays in the virtual machine."""


def code_dir(enabled: bool = True) -> Path | None:
    """Where compiled node functions are kept (``cache_dir() / "nodes"``), or None when they are
    not to be compiled (``enabled`` false, or ``FF_PLANNER_COMPILED_NODES=off``)."""
    if not enabled or switched_off(ENV_SWITCH):
        return None
    return cache_dir() / "nodes"


def _key(function: ca.Function, compiler: str) -> str:
    h = hashlib.sha256()
    for part in (ca.__version__, compiler, " ".join(COMPILER_FLAGS)):
        h.update(part.encode())
        h.update(b"\0")
    h.update(function.serialize().encode())
    return h.hexdigest()[:24]


def compiled(function: ca.Function, directory: Path, on_build: Callable[[str], None] | None = None, *, build: bool = True) -> ca.Function | None:
    """``function`` as compiled C (module text), or None where it stays in the virtual machine
    (too large, no compiler, the compiler failed: ``on_build`` is told why; or, with ``build``
    false, not compiled yet)."""
    lib = compiled_library(function, directory, on_build, build=build)
    return None if lib is None else load_library(function.name(), lib, on_build)


def load_library(name: str, lib: Path, on_build: Callable[[str], None] | None = None) -> ca.Function | None:
    """The function ``name`` of the shared object ``lib`` (a ``casadi.external``), or None if it
    cannot be loaded (the library is then removed)."""
    try:
        return ca.external(name, str(lib))
    except RuntimeError as exc:  # a damaged library: removed, so that the next process compiles it again
        lib.unlink(missing_ok=True)
        if on_build is not None:
            on_build(f"  {name}: {lib} could not be loaded ({str(exc)[:200]}): removed, not compiled")
        return None


def _never_compiled(function: ca.Function) -> str | None:
    """Why ``function`` is never compiled (over ``MAX_INSTRUCTIONS``, no compiler), or None."""
    n = function.n_instructions()
    if n > MAX_INSTRUCTIONS:
        return f"{n:,} instructions (over {MAX_INSTRUCTIONS:,})"
    if c_compiler() is None:
        return "no C compiler (gcc or $CC)"
    return None


def compilable(function: ca.Function) -> bool:
    """Whether ``function`` would be compiled at all; one that is not stays in the virtual
    machine for good."""
    return _never_compiled(function) is None


def compiled_library(function: ca.Function, directory: Path, on_build: Callable[[str], None] | None = None, *, build: bool = True) -> Path | None:
    """The shared object of ``function`` (compiled now if it is not yet and ``build``), or None
    (``compiled``)."""
    say = on_build or (lambda _text: None)
    n = function.n_instructions()
    never = _never_compiled(function)
    compiler = c_compiler()
    if never is not None or compiler is None:
        if build:
            say(f"  {function.name()}: {never or 'no C compiler'}: not compiled")
        return None
    lib = directory / f"{function.name()}_{_key(function, compiler)}.so"
    if not lib.exists():
        if not build:
            return None
        t0 = time.perf_counter()
        error = _build(function, compiler, lib)
        if error is not None:
            say(f"  {function.name()}: not compiled ({error})")
            return None
        say(f"  compiled {function.name()} ({n:,} instructions) in {time.perf_counter() - t0:.1f} s: {lib.name}")
    return lib


def node_recipe(chaser_parts: Mapping[str, Any], objective: str, clearance_hessian: str, clearance_rows: str) -> str | None:
    """The key of one set of node functions by what they are derived from: the chaser
    (``Chaser.fingerprint``), the objective and rows, the ff_planner source (``source_version``),
    CasADi, the compiler and its flags (None without a compiler). ``recall`` finds the set's
    libraries by it without deriving the functions (0.1-0.35 s per NLP) or serialising them for
    their own keys (0.06-0.2 s each)."""
    compiler = c_compiler()
    if compiler is None:
        return None
    what = {
        "format": RECIPE_FORMAT,
        "casadi": ca.__version__,
        "compiler": compiler,
        "flags": list(COMPILER_FLAGS),
        "source": source_version(),
        "chaser": dict(chaser_parts),
        "node": {"objective": objective, "clearance_hessian": clearance_hessian, "clearance_rows": clearance_rows},
    }
    return fingerprint_key(what)[:24]


def _recipe_file(directory: Path, recipe: str) -> Path:
    return directory / f"recipe_{recipe}.json"


def remember(directory: Path, recipe: str, libraries: Sequence[tuple[str, Path]]) -> None:
    """Write which libraries (function name, path) make the set of ``recipe`` (whole files only)."""
    data = {"format": RECIPE_FORMAT, "recipe": recipe, "functions": [[name, lib.name] for name, lib in libraries]}
    target = _recipe_file(directory, recipe)
    try:
        with tempfile.NamedTemporaryFile("w", dir=directory, suffix=".tmp", delete=False) as f:
            json.dump(data, f)
        os.replace(f.name, target)
    except OSError:
        pass  # a cache: the next process derives the functions and finds their libraries by their own keys


def recall(directory: Path, recipe: str, on_build: Callable[[str], None] | None = None) -> list[ca.Function] | None:
    """The compiled functions of the set of ``recipe`` in their order (``remember``), or None if
    any is missing (a damaged record is removed)."""
    path = _recipe_file(directory, recipe)
    try:
        data = json.loads(path.read_text())
        if data.get("format") != RECIPE_FORMAT or data.get("recipe") != recipe:
            raise ValueError("another recipe")
        named = [(str(name), directory / str(lib)) for name, lib in data["functions"]]
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        path.unlink(missing_ok=True)
        return None
    if not named or not all(lib.exists() for _, lib in named):
        return None
    functions = [load_library(name, lib, on_build) for name, lib in named]
    return None if any(f is None for f in functions) else [f for f in functions if f is not None]


def _build(function: ca.Function, compiler: str, lib: Path) -> str | None:
    """Have ``function`` compiled into ``lib`` by a compiler process of its own (``main``), and
    wait for it; returns None, or what went wrong.

    The process is detached (its own session): it finishes the library even when this one
    exits first (a CLI plan of a few seconds, a test), so the next process finds it. A lock file
    next to the library says a compilation is under way: another process waits for that one
    instead of compiling the same function again (a lock older than ``COMPILE_TIMEOUT_S`` is
    taken over)."""
    lock = lib.with_suffix(".lock")
    deadline = time.monotonic() + COMPILE_TIMEOUT_S
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
        if not _take_lock(lock):
            while not lib.exists() and lock.exists() and time.monotonic() < deadline:
                time.sleep(0.5)
            return None if lib.exists() else "another process's compilation did not finish"
        source = lib.with_suffix(f".{os.getpid()}.casadi")
        source.write_text(function.serialize())
        nice = shutil.which("nice")
        command = [*([nice, "-n", "19"] if nice else []), sys.executable, "-m", __name__, str(source), str(lib), compiler]
        with open(lib.with_suffix(".log"), "w") as log:
            proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        code = proc.wait(timeout=COMPILE_TIMEOUT_S)
        if code != 0 or not lib.exists():
            return f"the compiler process exited {code}: see {lib.with_suffix('.log')}"
        lib.with_suffix(".log").unlink(missing_ok=True)
    except (OSError, subprocess.SubprocessError) as exc:
        return str(exc)
    return None


def _take_lock(lock: Path) -> bool:
    """Create ``lock`` (True), or False if a compilation younger than ``COMPILE_TIMEOUT_S`` holds it."""
    try:
        os.close(os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except FileExistsError:
        try:
            stale = time.time() - lock.stat().st_mtime > COMPILE_TIMEOUT_S
        except OSError:
            stale = True
        if stale:
            lock.unlink(missing_ok=True)
            return _take_lock(lock)
        return False


def main(argv: list[str]) -> int:
    """The compiler process: ``python -m ff_planner.ocp.node_code FUNCTION.casadi LIB.so COMPILER``
    generates the C of the serialised function, compiles it and renames it into LIB.so."""
    source, lib, compiler = Path(argv[0]), Path(argv[1]), argv[2]
    try:
        function = ca.Function.deserialize(source.read_text())
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            name = f"{function.name()}.c"
            gen = ca.CodeGenerator(name, {"with_header": False})
            gen.add(function)
            gen.generate(tmp + os.sep)
            partial = Path(tmp, lib.name)
            cmd = [compiler, *COMPILER_FLAGS, "-o", str(partial), str(Path(tmp, name)), "-lm"]
            run = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=COMPILE_TIMEOUT_S)
            if run.returncode != 0:
                print(f"{compiler} exited {run.returncode}: {run.stderr[-2000:]}")
                return 1
            os.replace(partial, lib)  # whole files only
        return 0
    finally:
        source.unlink(missing_ok=True)
        lib.with_suffix(".lock").unlink(missing_ok=True)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
