"""§III-E, Eq. (11): the robot evaluation index ``Reval = RJ·Φ·CR`` ∈ [0, 1]; any factor at 0 discards it.

The reference of the product the service computes inline in :meth:`robots.selection.evaluator.Evaluator`
(``Reval = [rj * phi * cr …]``), with its input checks. Moved here from ``robots/indices/evaluation_index.py``
(issue 14): the service never called it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from robots.indices.index_errors import IndexInputError

FACTOR_NAMES = ("joint limits", "dexterity", "collision risk")
"""Names of the factors RJ, Φ, CR in the order they are checked (the reason names the first one at zero)."""


@dataclass(frozen=True)
class EvaluationIndex:
    """Eq. (11) for one robot."""

    Reval: float
    """RJ · Φ · CR in [0, 1]."""
    zero_factor: str | None
    """The first factor at 0 ("joint limits", "dexterity", "collision risk"), None when Reval > 0."""


def evaluation_index(RJ: float, Phi: float, CR: float) -> EvaluationIndex:
    """Eq. (11) ``Reval = RJ · Φ · CR``; each factor must be in [0, 1]."""
    factors = (RJ, Phi, CR)
    for name, value in zip(("RJ", "Phi", "CR"), factors, strict=True):
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise IndexInputError(name, f"must be in [0, 1], got {value}")
    zero = next((FACTOR_NAMES[j] for j, f in enumerate(factors) if f == 0.0), None)
    return EvaluationIndex(Reval=float(RJ * Phi * CR), zero_factor=zero)
