"""Where ff_planner finds its bundled files and keeps its caches."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["repo_root", "config_dir", "cache_dir", "resolve_repo_path"]


def repo_root() -> Path:
    """The repository (source tree) root: the folder that holds ``ff_planner/`` and ``config/``."""
    return Path(__file__).resolve().parent.parent


def config_dir() -> Path:
    """The bundled ``config/`` folder (URDFs, scenarios, node parameters)."""
    return repo_root() / "config"


def cache_dir() -> Path:
    """Root of ff_planner's on-disk caches.

    ``$FF_PLANNER_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/ff_planner``, else
    ``~/.cache/ff_planner``.
    """
    explicit = os.environ.get("FF_PLANNER_CACHE_DIR")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "ff_planner"


def resolve_repo_path(path: str | os.PathLike[str]) -> Path:
    """An absolute path for ``path``: kept if absolute, else taken relative to the repo root."""
    p = Path(path)
    return p if p.is_absolute() else repo_root() / p
