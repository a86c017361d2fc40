"""The built NLPs' functions kept on disk, so that a second process does not derive them again.

Building one NLP (``ff_planner.ocp.nlp.TranscribedNLP``) makes IPOPT's objective,
constraints, objective gradient, constraint Jacobian and Lagrangian Hessian
(``NLP_FUNCTIONS``). Assembled from one node's derivatives (the default,
``ff_planner.ocp.assembled``) that takes 0.4-0.9 s per NLP and an entry is 20-36 MB for the
planar chaser; loading it takes 0.2-0.35 s. In the expanded form (``assembly="expanded"``:
the whole NLP inlined into SX and differentiated) building took 3-20 s, loading 2-3 s, and an
entry 0.1-0.35 GB (the 30-node Chebyshev Hessian alone ~2 million SX instructions).

A cache entry lives in ``<root>/<key>/`` (``root`` defaults to
:func:`ff_planner.paths.cache_dir` ``/nlp``): one ``.casadi`` file per function and a
``manifest.json`` that says what it was built from. The key is the SHA-256 of everything the
functions depend on (``nlp_fingerprint``): the chaser (URDF text, root joint, grasp frame,
disabled collision pairs, the bridge's cache key), the NLP's structural settings
(``NLPKey``), the CasADi version and the ff_planner source code itself, so that any code
change makes a new entry rather than loading stale functions. Entries are written to a
temporary folder and renamed into place (a reader never sees half an entry; two processes
racing write equivalent entries and one wins). A damaged entry is reported and rebuilt, never
trusted: the manifest must name this key, and every function's sizes must match the NLP's.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import threading
from collections.abc import Callable, Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import casadi as ca

from ff_planner.errors import UsageError
from ff_planner.paths import cache_dir, switched_off

__all__ = ["NLP_FUNCTIONS", "NLPCache", "CacheMiss", "cache_enabled", "nlp_fingerprint", "fingerprint_key", "source_version"]

NLP_FUNCTIONS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")
"""The functions IPOPT calls, by CasADi's names: f(x, p), g(x, p), (f, grad f)(x, p),
(g, jac g)(x, p) and the upper triangle of the Lagrangian's Hessian (x, p, lam_f, lam_g)."""
MANIFEST = "manifest.json"
FORMAT = "ff_planner.nlp_cache/1"
DEFAULT_MAX_GB = 4.0
"""Default size limit of the cache folder, GB."""


_ROOT_MODULES = ("ff_planner.ocp.nlp", "ff_planner.transcription")
"""The modules an NLP is built by; with every ff_planner module they import (transitively),
their sources are part of the cache key."""


@lru_cache(maxsize=4)
def source_version(roots: tuple[str, ...] = _ROOT_MODULES) -> str:
    """SHA-256 of the sources the NLPs are built from: the files of the modules ``roots``
    (default ``_ROOT_MODULES``) and of every ff_planner module they import, found by reading
    their ``import`` statements. An edited transcription or problem never loads old NLPs; an
    edited node or CLI keeps them."""
    package = Path(__file__).resolve().parents[1]
    files = sorted(_module_closure(package, roots))
    h = hashlib.sha256()
    for path in files:
        h.update(str(path.relative_to(package)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _module_file(package: Path, module: str) -> list[Path]:
    """The source files of ``ff_planner.<...>`` module or package ``module`` (a package: its
    ``__init__.py``)."""
    parts = module.split(".")[1:]
    base = package.joinpath(*parts)
    if base.with_suffix(".py").is_file():
        return [base.with_suffix(".py")]
    if (base / "__init__.py").is_file():
        return [base / "__init__.py"]
    return []


def _module_closure(package: Path, roots: tuple[str, ...], imported: Callable[[str], list[str]] | None = None) -> set[Path]:
    """Files of the modules ``roots`` (packages: all their modules) and of the ff_planner
    modules they import, transitively (``imported``: a source's imported names, default
    ``_imported``)."""
    read = imported or _imported
    todo: list[Path] = []
    for module in roots:
        base = package.joinpath(*module.split(".")[1:])
        todo += sorted(base.glob("*.py")) if base.is_dir() else _module_file(package, module)
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for name in read(path.read_text()):
            if name == "ff_planner" or name.startswith("ff_planner."):
                todo += _module_file(package, name)
    return seen


_IMPORTS = re.compile(r"^[ \t]*(?:from[ \t]+(ff_planner(?:\.\w+)*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)|import[ \t]+(ff_planner(?:\.\w+)*))", re.M)
"""``from ff_planner... import names`` (parenthesised names over lines too) and ``import ff_planner...``,
at any indentation."""


def _imported(text: str) -> list[str]:
    """The ff_planner modules (and, for ``from m import a``, the candidates ``m.a``) a source
    imports, read off its import statements by a regular expression: parsing every file with
    ``ast`` took 0.3 s at each start-up. A line in a string that looks like an import adds a
    module (the key then covers one file more), never drops one."""
    names: list[str] = []
    for match in _IMPORTS.finditer(text):
        module, imported, plain = match.groups()
        if plain:
            names.append(plain)
            continue
        names.append(module)
        for part in re.sub(r"#[^\n]*", "", imported).strip().strip("()").split(","):
            word = part.split(" as ")[0].strip()
            if word.isidentifier():
                names.append(f"{module}.{word}")
    return names


def nlp_fingerprint(chaser_parts: Mapping[str, Any], nlp_key: Mapping[str, Any]) -> dict[str, Any]:
    """What a cache entry is built from, as JSON-able data (its SHA-256 is the entry's key)."""
    return {
        "format": FORMAT,
        "casadi": ca.__version__,
        "source": source_version(),
        "chaser": dict(chaser_parts),
        "nlp": dict(nlp_key),
    }


def fingerprint_key(fingerprint: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of a JSON-able fingerprint, its keys sorted: a cache entry's key."""
    return hashlib.sha256(json.dumps(fingerprint, sort_keys=True).encode()).hexdigest()


class CacheMiss(Exception):
    """No usable entry: absent, or damaged (the message says what was wrong)."""


class NLPCache:
    """A folder of NLP cache entries (see the module docstring).

    Args:
        root: the folder (default ``$FF_PLANNER_NLP_CACHE_DIR`` if set, else ``cache_dir() / "nlp"``).
        progress: called with a line of text when an entry is stored or found damaged.
        max_bytes: the folder's size limit: after a store, the least recently used entries
            are deleted until the rest fit (default ``$FF_PLANNER_NLP_CACHE_MAX_GB`` GB, else
            ``DEFAULT_MAX_GB``). An entry is 0.2-0.3 GB for the bundled chasers.
    """

    def __init__(
        self, root: Path | None = None, progress: Callable[[str], None] | None = None, max_bytes: int | None = None
    ) -> None:
        if max_bytes is None:
            max_bytes = _max_bytes_from_env()
        self.max_bytes = max_bytes
        if root is None:
            explicit = os.environ.get("FF_PLANNER_NLP_CACHE_DIR")
            root = Path(explicit) if explicit else cache_dir() / "nlp"
        self.root = Path(root)
        self.progress = progress
        self._lock = threading.Lock()

    def key(self, fingerprint: Mapping[str, Any]) -> str:
        return fingerprint_key(fingerprint)

    def directory(self, fingerprint: Mapping[str, Any]) -> Path:
        return self.root / self.key(fingerprint)

    def _say(self, text: str) -> None:
        if self.progress is not None:
            self.progress(text)

    def load(self, fingerprint: Mapping[str, Any], sizes: Mapping[str, int]) -> dict[str, ca.Function]:
        """The entry's functions; raises CacheMiss if there is none or it does not fit.

        ``sizes``: the NLP's ``nx`` (decision variables), ``np`` (parameters) and ``ng``
        (constraint rows), checked against every loaded function."""
        key = self.key(fingerprint)
        directory = self.root / key
        manifest_path = directory / MANIFEST
        if not manifest_path.is_file():
            raise CacheMiss(f"no entry {key[:12]} in {self.root}")
        try:
            manifest = json.loads(manifest_path.read_text())
            if manifest.get("key") != key or manifest.get("fingerprint") != json.loads(json.dumps(fingerprint)):
                raise CacheMiss(f"{manifest_path} describes another NLP")
            functions = {}
            for name in NLP_FUNCTIONS:
                path = directory / f"{name}.casadi"
                if not path.is_file():
                    raise CacheMiss(f"{path} is missing")
                functions[name] = ca.Function.load(str(path))
            _check_sizes(functions, sizes)
            manifest_path.touch()  # used now: the last to be pruned
        except CacheMiss as exc:
            self._discard(directory, str(exc))
            raise
        except (OSError, ValueError, RuntimeError) as exc:
            message = f"entry {directory} could not be loaded: {exc}"
            self._discard(directory, message)
            raise CacheMiss(message) from exc
        return functions

    def _discard(self, directory: Path, reason: str) -> None:
        self._say(f"NLP cache: {reason}; the entry is discarded and the NLP rebuilt")
        shutil.rmtree(directory, ignore_errors=True)

    def store(self, fingerprint: Mapping[str, Any], functions: Mapping[str, ca.Function], build_s: float) -> Path | None:
        """Write an entry (atomically); returns its folder, or None if it could not be written
        (the reason goes to ``progress``: a read-only or full disk is not an error)."""
        key = self.key(fingerprint)
        directory = self.root / key
        if (directory / MANIFEST).is_file():
            return directory
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{key[:12]}.", dir=self.root))
        except OSError as exc:
            self._say(f"NLP cache: cannot write to {self.root} ({exc}); the NLP is not cached")
            return None
        try:
            for name in NLP_FUNCTIONS:
                functions[name].save(str(tmp / f"{name}.casadi"))
            manifest = {"key": key, "fingerprint": fingerprint, "build_s": build_s}
            (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True))
            try:
                tmp.rename(directory)
            except OSError:
                if not (directory / MANIFEST).is_file():
                    raise
                # another process stored the same entry first: it is equivalent
                shutil.rmtree(tmp, ignore_errors=True)
        except (OSError, RuntimeError) as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            self._say(f"NLP cache: writing {directory} failed ({exc}); the NLP is not cached")
            return None
        self.prune(keep=directory)
        return directory

    def entries(self) -> list[tuple[Path, int, float]]:
        """(folder, bytes, last use as a POSIX time) of every complete entry."""
        found = []
        for manifest in self.root.glob(f"*/{MANIFEST}"):
            try:
                size = sum(f.stat().st_size for f in manifest.parent.iterdir())
                found.append((manifest.parent, size, manifest.stat().st_mtime))
            except OSError:
                continue  # being deleted by another process
        return found

    def prune(self, keep: Path | None = None) -> list[Path]:
        """Delete the least recently used entries until the folder fits in ``max_bytes``
        (never ``keep``); returns the deleted folders."""
        entries = sorted(self.entries(), key=lambda e: e[2])
        total = sum(size for _, size, _ in entries)
        deleted = []
        for directory, size, _ in entries:
            if total <= self.max_bytes:
                break
            if directory == keep:
                continue
            shutil.rmtree(directory, ignore_errors=True)
            total -= size
            deleted.append(directory)
        if deleted:
            self._say(f"NLP cache: deleted {len(deleted)} least recently used entries to stay under {self.max_bytes / 1e9:.1f} GB")
        return deleted


def cache_enabled() -> bool:
    """False when ``$FF_PLANNER_NLP_CACHE`` is ``0``, ``off``, ``no`` or ``false``."""
    return not switched_off("FF_PLANNER_NLP_CACHE")


def _max_bytes_from_env() -> int:
    text = os.environ.get("FF_PLANNER_NLP_CACHE_MAX_GB", "").strip()
    if not text:
        return int(DEFAULT_MAX_GB * 1e9)
    try:
        gb = float(text)
    except ValueError:
        gb = math.nan
    if not (math.isfinite(gb) and 0 <= gb <= 1e6):
        raise UsageError(f"FF_PLANNER_NLP_CACHE_MAX_GB must be a size in GB between 0 and 1e6, got {text!r}")
    return int(gb * 1e9)


def _check_sizes(functions: Mapping[str, ca.Function], sizes: Mapping[str, int]) -> None:
    nx, n_p, ng = sizes["nx"], sizes["np"], sizes["ng"]
    expect_in = {
        "nlp_f": [nx, n_p],
        "nlp_g": [nx, n_p],
        "nlp_grad_f": [nx, n_p],
        "nlp_jac_g": [nx, n_p],
        "nlp_hess_l": [nx, n_p, 1, ng],
    }
    expect_out = {
        "nlp_f": [(1, 1)],
        "nlp_g": [(ng, 1)],
        "nlp_grad_f": [(1, 1), (nx, 1)],
        "nlp_jac_g": [(ng, 1), (ng, nx)],
        "nlp_hess_l": [(nx, nx)],
    }
    for name, f in functions.items():
        got_in = [f.numel_in(i) for i in range(f.n_in())]
        got_out = [(f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
        if got_in != expect_in[name] or got_out != expect_out[name]:
            raise CacheMiss(
                f"{name} has inputs {got_in} and outputs {got_out}, the NLP needs {expect_in[name]} and {expect_out[name]}"
            )
