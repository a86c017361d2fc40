"""The node's deprecated parameter names (issue #24: one set of names).

Until release 0.3 the node's parameters had names of their own for six request fields
(``kappa1..kappa3``, ``collocation_nodes``, ``target.grasp_point``, ...); they now carry the
scenario file's names (``kappa``, ``nodes``, ``target.grasp_point_body``, ...). The old names
are still accepted for one release, with a deprecation warning: a batch that sets an old name
also sets its new one, and a batch that sets a new name also sets the old one, so both read
the same (``ros2 param get``) and the planner reads only the new ones.

No ROS here: ``with_aliases`` works on ``name -> value`` dicts; the node calls it from its
pre-set-parameters callback and on its start-up overrides.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["Alias", "DEPRECATED", "DEPRECATED_BY_OLD", "REMOVED_IN", "with_aliases", "alias_conflict", "deprecation_notice"]

REMOVED_IN = "0.4"
"""The release that will no longer accept the old names."""


@dataclass(frozen=True)
class Alias:
    old: str
    new: str
    index: int | None = None
    """The element of the new (array) parameter that the old one is (None: the whole value)."""

    @property
    def target(self) -> str:
        """What the old name stands for: ``kappa[0]`` or ``nodes``."""
        return self.new if self.index is None else f"{self.new}[{self.index}]"


DEPRECATED: tuple[Alias, ...] = (
    Alias("kappa1", "kappa", 0),
    Alias("kappa2", "kappa", 1),
    Alias("kappa3", "kappa", 2),
    Alias("collocation_nodes", "nodes"),
    Alias("target.grasp_point", "target.grasp_point_body"),
    Alias("target.approach_axis", "target.approach_axis_body"),
    Alias("target.grasp_x_axis", "target.grasp_x_axis_body"),
    Alias("target.feature_radius", "target.feature_radius_m"),
)
DEPRECATED_BY_OLD = {a.old: a for a in DEPRECATED}


def deprecation_notice(old: str) -> str:
    """The warning an old name's use gets."""
    a = DEPRECATED_BY_OLD[old]
    return f"parameter {old} is deprecated and will be removed in {REMOVED_IN}: use {a.target}"


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _element(value: Any, index: int) -> Any:
    """``value[index]`` when ``value`` is a sequence of numbers that long, else None."""
    if isinstance(value, str | bytes | Mapping):
        return None
    try:
        v = value[index]
    except (IndexError, TypeError, KeyError):
        return None
    return float(v) if _is_number(v) else None


def _comparable(value: Any) -> Any:
    """A value as compared across names: a sequence (list, tuple, ``array.array``) as a list."""
    if isinstance(value, str | bytes | Mapping) or not hasattr(value, "__iter__"):
        return value
    return list(value)


def with_aliases(changes: Mapping[str, Any], current: Mapping[str, Any]) -> dict[str, Any]:
    """``changes`` with each alias's other name set too: an old name given sets its new one
    (an element of it: ``kappa2 = 0.05`` sets ``kappa = [k1, 0.05, k3]`` from ``current``
    and the batch), a new name given sets its old ones. A name the batch gives itself is never
    overwritten (``alias_conflict`` tells when the two disagree); a value of the wrong type
    is not carried over (the validation refuses it under the name it was given)."""
    out = dict(changes)
    for a in DEPRECATED:
        if a.old not in changes or a.new in changes:
            continue
        v = changes[a.old]
        if a.index is None:
            out[a.new] = v
        elif _is_number(v):
            vec = out.get(a.new, current.get(a.new))
            if vec is not None and _element(vec, a.index) is not None:
                vec = [float(x) for x in vec]
                vec[a.index] = float(v)
                out[a.new] = vec
    for a in DEPRECATED:
        if a.old in changes or a.new not in out:
            continue
        v = out[a.new] if a.index is None else _element(out[a.new], a.index)
        if v is not None:
            out[a.old] = v
    return out


def alias_conflict(changes: Mapping[str, Any]) -> str | None:
    """Why a batch that gives both an old name and its new one must be refused (they
    disagree), or None."""
    for a in DEPRECATED:
        if a.old not in changes or a.new not in changes:
            continue
        old, new = changes[a.old], changes[a.new]
        if a.index is not None:
            new = _element(new, a.index)
            same = new is not None and _is_number(old) and float(old) == new
        else:
            same = _comparable(old) == _comparable(new)
        if not same:
            return f"{a.old} (deprecated: {a.target}) is {old!r} but {a.target} is {new!r} in the same change: give {a.target} only"
    return None
