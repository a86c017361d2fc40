"""Symbolic (CasADi) views of a chaser, made by the Pinocchio -> CasADi bridge.

The pip ``pin`` wheel has no ``pinocchio.casadi`` module, so the symbolic model comes from a
small C++ executable, ``ff_planner_bridge`` (source: ``ff_planner/model/bridge.cpp``), built
by the set-up against the ``pin`` and ``casadi`` wheels. It parses the URDF, casts the model
to ``pinocchio::ModelTpl<casadi::SX>`` and writes serialized ``casadi.Function`` files.

This module runs the bridge once per (URDF content, root joint, frame list, bridge version),
keeps the result on disk under :func:`ff_planner.paths.cache_dir` ``/bridge/<sha256>/`` and
in memory, and loads the functions with ``casadi.Function.load``.

Conventions are Pinocchio's: ``q`` (size nq) then ``v`` (size nv), the root-joint velocity in
the base's LOCAL frame; frame velocities LOCAL_WORLD_ALIGNED; SI units. Function signatures
are listed in ``bridge.cpp``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ff_planner.errors import BridgeError, ModelError
from ff_planner.paths import cache_dir

__all__ = ["SymbolicModel", "find_bridge", "bridge_version", "load_symbolic_model", "to_numpy"]

BRIDGE_EXECUTABLE = "ff_planner_bridge"
_CORE_FUNCTIONS = (
    "aba",
    "rnea",
    "crba",
    "nle",
    "ccrba",
    "com",
    "kinetic_energy",
    "integrate",
    "difference",
)
_memory_cache: dict[str, SymbolicModel] = {}
_memory_lock = threading.Lock()


@dataclass(frozen=True)
class SymbolicModel:
    """CasADi functions of one chaser model (all built from Pinocchio's algorithms).

    Attributes:
        key: the cache key (sha256 hex) this model was loaded under.
        directory: folder holding the ``.casadi`` files and ``manifest.json``.
        manifest: the bridge's manifest (sizes, joint and frame names, function list).
        aba: ``(q, v, tau) -> a``, forward dynamics, M(q) a + b(q, v) = tau.
        rnea: ``(q, v, a) -> tau``, inverse dynamics.
        crba: ``q -> M``, the full symmetric joint-space inertia matrix (nv x nv).
        nle: ``(q, v) -> b``, nonlinear effects C(q, v) v + g(q).
        ccrba: ``(q, v) -> (Ag, hg, com)``: centroidal momentum matrix (6 x nv, linear rows
            first), centroidal momentum hg = Ag v [N s; N m s] about the centre of mass with
            world-aligned axes, and the centre of mass (world, m).
        com: ``(q, v) -> (com, vcom)``, centre of mass position [m] and velocity [m/s], world.
        kinetic_energy: ``(q, v) -> T`` [J].
        integrate: ``(q, dv) -> q (+) dv`` on the configuration manifold.
        difference: ``(q0, q1) -> q1 (-) q0`` in the tangent space.
    """

    key: str
    directory: Path
    manifest: dict[str, Any]
    aba: ca.Function
    rnea: ca.Function
    crba: ca.Function
    nle: ca.Function
    ccrba: ca.Function
    com: ca.Function
    kinetic_energy: ca.Function
    integrate: ca.Function
    difference: ca.Function
    _frames: dict[str, int] = field(repr=False)
    _joints: dict[str, int] = field(repr=False)
    _loaded: dict[str, ca.Function] = field(default_factory=dict, repr=False, compare=False)

    @property
    def nq(self) -> int:
        return int(self.manifest["nq"])

    @property
    def nv(self) -> int:
        return int(self.manifest["nv"])

    @property
    def frame_names(self) -> list[str]:
        """Names of the frames with placement/velocity functions, in model order."""
        return list(self._frames)

    def frame_placement(self, frame: str) -> ca.Function:
        """``q -> (p, R)``: world position [m] and rotation of ``frame``."""
        return self._load(f"frame_placement_{self._frame_id(frame)}")

    def frame_velocity(self, frame: str) -> ca.Function:
        """``(q, v) -> (v_lin, v_ang)``: velocity of ``frame`` [m/s, rad/s], LOCAL_WORLD_ALIGNED."""
        return self._load(f"frame_velocity_{self._frame_id(frame)}")

    def joint_placement(self, joint: str) -> ca.Function:
        """``q -> (p, R)``: world placement of the frame of ``joint``."""
        if joint not in self._joints:
            raise ModelError(f"joint '{joint}' is not in the model (joints: {sorted(self._joints)})")
        return self._load(f"joint_placement_{self._joints[joint]}")

    def _frame_id(self, frame: str) -> int:
        if frame not in self._frames:
            raise ModelError(
                f"frame '{frame}' has no symbolic functions (exported frames: {self.frame_names})"
            )
        return self._frames[frame]

    def _load(self, name: str) -> ca.Function:
        f = self._loaded.get(name)
        if f is None:
            f = self._loaded[name] = _load_function(self.directory, name)
        return f


def to_numpy(value: ca.DM | float) -> np.ndarray:
    """A numeric CasADi result (``DM``) as a float numpy array of the same 2-D shape."""
    if isinstance(value, ca.DM):
        return value.full()
    return np.asarray(value, dtype=float)


def find_bridge() -> Path:
    """Locate the ``ff_planner_bridge`` executable.

    Looks at ``$FF_PLANNER_BRIDGE``, then ``<sys.prefix>/bin`` (where the set-up installs it),
    then ``$PATH``.

    Raises:
        BridgeError: if it is nowhere; the message says how to build it.
    """
    explicit = os.environ.get("FF_PLANNER_BRIDGE")
    candidates = [Path(explicit)] if explicit else []
    candidates.append(Path(sys.prefix) / "bin" / BRIDGE_EXECUTABLE)
    on_path = shutil.which(BRIDGE_EXECUTABLE)
    if on_path:
        candidates.append(Path(on_path))
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise BridgeError(
        f"{BRIDGE_EXECUTABLE} not found (looked at {[str(c) for c in candidates]}); "
        "build it with `make setup` (or tools/build_bridge.sh VENV OUTPUT) "
        "or point FF_PLANNER_BRIDGE at it"
    )


def bridge_version(bridge: Path | None = None) -> str:
    """The version line the bridge prints (part of every cache key)."""
    exe = bridge or find_bridge()
    try:
        out = subprocess.run(
            [str(exe), "--version"], check=True, capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.SubprocessError) as exc:
        raise BridgeError(f"{exe} --version failed: {exc}") from exc
    return out.stdout.strip()


def load_symbolic_model(
    urdf_xml: str,
    root_joint: str,
    frames: Sequence[str] | None = None,
    *,
    cache_root: Path | None = None,
) -> SymbolicModel:
    """Symbolic functions of the model in ``urdf_xml`` with root joint ``root_joint``.

    Runs the bridge only if this (URDF, root joint, frames, bridge version) is not cached on
    disk yet; repeated calls in one process return the same object.

    Args:
        urdf_xml: URDF document (the XML text, not a path).
        root_joint: ``"planar"`` or ``"free_flyer"``.
        frames: frames to export placement and velocity functions for; ``None`` exports all.
        cache_root: override of the cache folder (default ``cache_dir() / "bridge"``).

    Raises:
        ModelError: the URDF cannot be parsed or a frame does not exist.
        BridgeError: the bridge is missing, failed or wrote an incomplete result.
    """
    if root_joint not in ("planar", "free_flyer"):
        raise ModelError(f"root_joint must be 'planar' or 'free_flyer', got {root_joint!r}")
    bridge = find_bridge()
    version = bridge_version(bridge)
    frame_list = list(frames) if frames is not None else None
    key = _cache_key(version, urdf_xml, root_joint, frame_list)
    with _memory_lock:
        cached = _memory_cache.get(key)
        if cached is not None:
            return cached
        root = cache_root if cache_root is not None else cache_dir() / "bridge"
        directory = root / key
        if not (directory / "manifest.json").is_file():
            _run_bridge(bridge, urdf_xml, root_joint, frame_list, directory)
        model = _load_directory(key, directory)
        _memory_cache[key] = model
        return model


def _cache_key(version: str, urdf_xml: str, root_joint: str, frames: list[str] | None) -> str:
    h = hashlib.sha256()
    for part in (version, root_joint, json.dumps(frames), urdf_xml):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def _run_bridge(
    bridge: Path, urdf_xml: str, root_joint: str, frames: list[str] | None, directory: Path
) -> None:
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=directory.name[:12] + ".", dir=directory.parent))
    cmd = [str(bridge), "--urdf", "-", "--root", root_joint, "--out", str(tmp)]
    if frames:
        cmd += ["--frames", ",".join(frames)]
    try:
        proc = subprocess.run(cmd, input=urdf_xml, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.SubprocessError) as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise BridgeError(f"running {bridge} failed: {exc}") from exc
    if proc.returncode != 0:
        shutil.rmtree(tmp, ignore_errors=True)
        message = proc.stderr.strip() or f"exit code {proc.returncode}"
        error = ModelError if proc.returncode == 2 else BridgeError
        raise error(message)
    try:
        tmp.rename(directory)
    except OSError:
        # Another process cached the same model first; its result is equivalent.
        shutil.rmtree(tmp, ignore_errors=True)


def _load_function(directory: Path, name: str) -> ca.Function:
    path = directory / f"{name}.casadi"
    if not path.is_file():
        raise BridgeError(f"bridge output {path} is missing; delete {directory} to rebuild it")
    return ca.Function.load(str(path))


def _load_directory(key: str, directory: Path) -> SymbolicModel:
    try:
        manifest = json.loads((directory / "manifest.json").read_text())
    except (OSError, ValueError) as exc:
        raise BridgeError(f"bad bridge manifest in {directory}: {exc}") from exc
    frames = dict(zip(manifest["frame_names"], manifest["frame_ids"], strict=True))
    joints = {name: i for i, name in enumerate(manifest["joint_names"]) if i > 0}
    functions = {name: _load_function(directory, name) for name in _CORE_FUNCTIONS}
    return SymbolicModel(
        key=key, directory=directory, manifest=manifest, _frames=frames, _joints=joints, **functions
    )
