"""Structured LMI variables that make gain recovery exact (ERRATA A2).

With ``W = diag(W11, W22)`` and ``C W22 = N C``, the products ``P W^-1`` and
``R W^-1`` of Theorem 1 have exactly the shapes ``[K2 - K1 C, -K1 C]`` and
``[[0, L C], [0, -L C]]``. For a full-row-rank ``C = U [S 0] V^T`` (SVD), every
such ``W22`` is ``V diag(X, Y) V^T`` with ``X, Y`` symmetric, and then
``N = U S X S^-1 U^T``. For ``C = [1 0]`` this is ``W22 = diag(n, w)``, ``N = n``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import DimensionError

__all__ = ["OutputStructure"]


class OutputStructure:
    """The change of basis that turns ``C W22 = N C`` into a block-diagonal ``W22``."""

    def __init__(self, C: np.ndarray) -> None:
        C = np.atleast_2d(np.asarray(C, dtype=float))
        p, n = C.shape
        U, s, Vt = np.linalg.svd(C)
        if s.size < p or s[-1] <= 1e-12 * max(1.0, s[0]):
            raise DimensionError(f"C: expected full row rank {p} for gain recovery, got singular values {s}")
        self.C, self.p, self.n = C, p, n
        self.V = Vt.T
        self.US = U * s             # U diag(s)
        self.US_inv = np.linalg.inv(self.US)

    def declare(self, prog: Any, prefix: str) -> None:
        """Declare the free symmetric blocks ``{prefix}X`` (p x p) and ``{prefix}Y``."""
        prog.symmetric(prefix + "X", self.p)
        if self.n > self.p:
            prog.symmetric(prefix + "Y", self.n - self.p)

    def W22(self, v: Any, o: Any, prefix: str) -> Any:
        X = getattr(v, prefix + "X")
        if self.n == self.p:
            inner = X
        else:
            inner = o.block([[X, o.zeros(self.p, self.n - self.p)],
                             [o.zeros(self.n - self.p, self.p), getattr(v, prefix + "Y")]])
        return o.mm(o.c(self.V), inner, o.c(self.V.T))

    def W(self, v: Any, o: Any, prefix: str) -> Any:
        """``diag(W11, W22)``, the structured Lyapunov variable of Theorem 1 and (66)-(70)."""
        n = self.n
        return o.block([[v.W11, o.zeros(n, n)], [o.zeros(n, n), self.W22(v, o, prefix)]])

    def observer_term(self, Z: Any, o: Any) -> Any:
        """``[[0, Z C], [0, -Z C]]``: the structured ``R`` (Theorem 1) or ``R_d`` ((66)-(70))."""
        ZC = o.mm(Z, o.c(self.C))
        return o.block([[o.zeros(self.n, self.n), ZC], [o.zeros(self.n, self.n), -ZC]])

    def N(self, values: dict[str, np.ndarray], prefix: str) -> np.ndarray:
        """``N`` with ``C W22 = N C`` at the solution."""
        return self.US @ values[prefix + "X"] @ self.US_inv
