"""The paper's composite matrices (13): the one place they are built.

The laws use them for their delay-free closed loops and repetitive-process forms, the
LMIs of the designs for their blocks.
"""

from __future__ import annotations

from typing import Any

from dataclasses import dataclass

import numpy as np

__all__ = ["Composite", "observer_term"]


@dataclass(frozen=True)
class Composite:
    """The paper's composite matrices (13) for a process and a radius.

    ``A1 = diag(A, A)``, ``B1 = [B; 0]``, ``Bd_hat = [0; Bd]``, ``Ct = [C C]``,
    ``D0 = r [0; D]`` (radius folded in, ERRATA A10), ``F1 = [Fa Fa]``.
    """

    n: int
    m: int
    p: int
    nd: int
    q: int
    A1: np.ndarray
    B1: np.ndarray
    Bdh: np.ndarray
    Ct: np.ndarray
    D0: np.ndarray
    D0u: np.ndarray
    F1: np.ndarray
    Fb: np.ndarray
    radius: float

    @classmethod
    def of(cls, process: Any, radius: float) -> "Composite":
        A, B, C, Bd = process.A, process.B, process.C, process.Bd
        n, m = B.shape
        p, nd = C.shape[0], Bd.shape[1]
        Z = np.zeros
        if process.uncertainty is None:
            D, Fa, Fb = Z((n, 1)), Z((1, n)), Z((1, m))
        else:
            D, Fa, Fb = process.uncertainty.D, process.uncertainty.Fa, process.uncertainty.Fb
        q = D.shape[1]
        return cls(n=n, m=m, p=p, nd=nd, q=q,
                   A1=np.block([[A, Z((n, n))], [Z((n, n)), A]]),
                   B1=np.vstack([B, Z((n, m))]),
                   Bdh=np.vstack([Z((n, nd)), Bd]),
                   Ct=np.hstack([C, C]),
                   D0=radius * np.vstack([Z((n, q)), D]),
                   D0u=np.vstack([Z((n, q)), D]),
                   F1=np.hstack([Fa, Fa]),
                   Fb=np.asarray(Fb, dtype=float),
                   radius=radius)

    def B1_at(self, kappa: float) -> np.ndarray:
        """``B1 + [0; dB]``: the plant's input matrix in (13) at a frozen ``Delta = kappa I``."""
        return self.B1 + self.D0u @ (float(kappa) * np.eye(self.q)) @ self.Fb

    def closed_loop_A(self, Ktilde: np.ndarray, Ltilde: np.ndarray, kappa: float | np.ndarray = 0.0) -> np.ndarray:
        """``A_hat = A1 + B1 K~ + L~ + [0; D] Delta (F1 + Fb K~)`` for ``Delta = kappa I`` (or a matrix)."""
        A = self.A1 + self.B1 @ Ktilde + Ltilde
        Delta = kappa if np.ndim(kappa) == 2 else float(kappa) * np.eye(self.q)
        return A + self.D0u @ Delta @ (self.F1 + self.Fb @ Ktilde)


def observer_term(L: np.ndarray, C: np.ndarray) -> np.ndarray:
    """``L~ = [[0, L C], [0, -L C]]`` of (13) and (62): the observer's part of ``A_hat``."""
    LC = L @ C
    Z = np.zeros((LC.shape[0], LC.shape[0]))
    return np.block([[Z, LC], [Z, -LC]])
