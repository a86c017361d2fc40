"""Direct transcriptions of the continuous-time problem on normalised time tau in [0, 1].

Each transcription fixes node times tau_k (t_k = tau_k t_f), the collocation defects, a
quadrature rule and the interpolant through the node values:
  * ``trapezoidal``: uniform nodes, trapezoidal defects and quadrature, piecewise-linear
    interpolation (the paper's step 1);
  * ``chebyshev_lobatto``: one global segment on Chebyshev-Lobatto nodes, barycentric
    differentiation matrix, Clenshaw-Curtis weights, barycentric Lagrange interpolation
    (the paper's step 2).
"""

from ff_planner.transcription.base import Transcription, get_transcription
from ff_planner.transcription.chebyshev_lobatto import ChebyshevLobatto
from ff_planner.transcription.trapezoidal import Trapezoidal

__all__ = ["ChebyshevLobatto", "Transcription", "Trapezoidal", "get_transcription", "METHODS"]

METHODS = ("trapezoidal", "chebyshev_lobatto")
