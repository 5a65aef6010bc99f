"""Errors of the gait analysis."""
from __future__ import annotations

from slipcas.errors import SlipcasError


class NoFixedPoint(SlipcasError, RuntimeError):
    """No periodic gait was found: Newton on ``map(X, u, p) - X`` did not converge from
    any seed, or every seed's stride failed. The message names the best residual and
    where it was reached."""


class NoViableCell(SlipcasError, RuntimeError):
    """A viability computation found no viable cell on its grid (every state-action pair
    falls, reverses or leaves the grid), raised when ``viability(..., require=True)``."""
