"""Where ff_planner finds its bundled files and keeps its caches.

Two layouts: the source tree (``make setup`` installs it editable: the files are next to the
code), and an installed package (``colcon build``: the code in ``lib/python3.*/site-packages``,
the files under ``share/ff_planner``, found through the ament index of ``AMENT_PREFIX_PATH``).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from ff_planner.errors import ConfigError

__all__ = [
    "source_tree", "data_root", "repo_root", "config_dir", "msg_dir", "cache_dir", "resolve_repo_path", "switched_off", "OFF_VALUES",
    "c_compiler",
]

PACKAGE = "ff_planner"
OFF_VALUES = ("0", "off", "no", "false")
"""What an environment switch (``FF_PLANNER_NLP_CACHE``, ``FF_PLANNER_COMPILED_NODES``,
``FF_PLANNER_MALLOC_TUNING``) is set to, in any case and with spaces around, to turn off."""
MSG_PACKAGE = "ff_planner_msgs"


def source_tree() -> Path | None:
    """The source tree this module runs from (the folder with ``setup.py``, ``ff_planner/``
    and ``config/``), or None when it runs from an installed package."""
    root = Path(__file__).resolve().parent.parent
    return root if (root / "setup.py").is_file() and (root / "config" / "ff_planner.yaml").is_file() else None


def _share(package: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError) as exc:
        prefixes = os.environ.get("AMENT_PREFIX_PATH", "")
        raise ConfigError(
            f"ff_planner runs from an installed package but '{package}' is not in the ament index "
            f"(AMENT_PREFIX_PATH={prefixes!r}): source the workspace's install/setup.bash"
        ) from exc


def data_root() -> Path:
    """The root of the bundled files (``config/``, ``test/data/``): the source tree, or the
    installed ``share/ff_planner``."""
    return source_tree() or _share(PACKAGE)


def repo_root() -> Path:
    """The source tree's root when running from it, else the installed share directory
    (``data_root``): what relative paths in parameters and scenario files are taken from."""
    return data_root()


def config_dir() -> Path:
    """The bundled ``config/`` folder (URDFs, scenarios, node parameters)."""
    return data_root() / "config"


def msg_dir() -> Path:
    """The ``.msg`` definitions of ff_planner_msgs (for rosbags' type store)."""
    root = source_tree()
    return root / "msg_defs" / MSG_PACKAGE / "msg" if root is not None else _share(MSG_PACKAGE) / "msg"


def switched_off(variable: str) -> bool:
    """Whether the environment switch ``variable`` is set to one of ``OFF_VALUES``."""
    return os.environ.get(variable, "").strip().lower() in OFF_VALUES


def c_compiler() -> str | None:
    """The C compiler the compiled functions are built with: ``$CC``, else ``gcc``, found on the
    PATH (None: there is none, and everything stays in CasADi's virtual machine)."""
    return shutil.which(os.environ.get("CC", "gcc"))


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
    """An absolute path for ``path``: kept if absolute, else taken relative to ``data_root``."""
    p = Path(path)
    return p if p.is_absolute() else data_root() / p
