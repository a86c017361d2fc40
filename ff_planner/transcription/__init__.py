"""Direct transcriptions of the continuous-time problem on normalised time tau in [0, 1].

Each transcription fixes node times tau_k (t_k = tau_k t_f), the collocation defects, a
quadrature rule and the interpolant through the node values:
  * ``trapezoidal``: uniform nodes, trapezoidal defects and quadrature, piecewise-linear
    interpolation (the paper's step 1);
  * ``chebyshev_lobatto``: one global segment on Chebyshev-Lobatto nodes, barycentric
    differentiation matrix, Clenshaw-Curtis weights, barycentric Lagrange interpolation
    (the paper's step 2);
  * ``hp_chebyshev``: K Chebyshev-Lobatto segments sharing their ends (the paper's scheme
    cut into pieces: a block-banded NLP instead of a dense one; experimental);
  * ``hp_radau``: K short Legendre-Gauss-Radau segments (block-sparse, no overshoot of a
    global polynomial between nodes);
  * ``shooting``: not a collocation: uniform knots, RK4 on piecewise-linear torques between
    them (``rk4_shooting``; solved in stage-wise form by SQP, ``ff_planner.ocp.stagewise``).

The registry (``METHODS``, ``get_transcription``) lives here; the modules below import only
``base`` and ``segments`` (the hp transcriptions' shared parts), so there is no import circle.
"""

from __future__ import annotations

from typing import Literal, get_args

from ff_planner.errors import SettingsError
from ff_planner.transcription.base import Transcription
from ff_planner.transcription.chebyshev_lobatto import ChebyshevLobatto
from ff_planner.transcription.hp_chebyshev import HPChebyshev
from ff_planner.transcription.hp_radau import HPRadau
from ff_planner.transcription.rk4_shooting import RK4Shooting
from ff_planner.transcription.trapezoidal import Trapezoidal

__all__ = ["ChebyshevLobatto", "HPChebyshev", "HPRadau", "Method", "METHODS", "RK4Shooting", "Transcription", "Trapezoidal", "get_transcription"]

Method = Literal["trapezoidal", "chebyshev_lobatto", "hp_chebyshev", "hp_radau", "shooting"]
"""Name of a transcription."""
METHODS: tuple[str, ...] = get_args(Method)

_CLASSES: dict[str, type[Transcription]] = {
    "trapezoidal": Trapezoidal,
    "chebyshev_lobatto": ChebyshevLobatto,
    "hp_chebyshev": HPChebyshev,
    "hp_radau": HPRadau,
    "shooting": RK4Shooting,
}


def get_transcription(name: str, nodes: int) -> Transcription:
    """The transcription called ``name`` with ``nodes`` nodes."""
    if name not in _CLASSES:
        raise SettingsError(f"unknown transcription method {name!r}; known: {sorted(_CLASSES)}")
    return _CLASSES[name](nodes)
