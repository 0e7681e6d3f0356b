"""The 2D Lyapunov test (30) of stability along the trial, as an LMI (through :mod:`ilc_control.lmi`)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..exceptions import NOT_CERTIFIED, DimensionError
from ..lmi import LMIProgram
from ..lmi.program import Builder

__all__ = ["lyapunov_test"]


def lyapunov_test(Xis: np.ndarray | Sequence[np.ndarray], n_state: int, *, block_diagonal: bool = True,
                  solver: str = "cvxopt") -> tuple[bool, float]:
    """The 2D Lyapunov test (30): is there ``S > 0`` with ``Xi^T S Xi - S < 0`` for every Xi given?

    Parameters
    ----------
    Xis : array or sequence of arrays
        One system matrix, or several (e.g. the vertices of the uncertainty set): one
        common S must work for all.
    n_state : int
        Size of the state block; ``S = diag(S_state, S_pass)`` when ``block_diagonal``
        (ERRATA A5), a full S otherwise.

    Returns
    -------
    (bool, float)
        Feasible, and the certified margin (0 when infeasible).
    """

    if isinstance(Xis, np.ndarray) and Xis.ndim == 2:
        Xis = [Xis]
    Xis = [np.atleast_2d(np.asarray(X, dtype=float)) for X in Xis]
    N = Xis[0].shape[0]
    if any(X.shape != (N, N) for X in Xis):
        raise DimensionError(f"Xi: expected square matrices of one size, got {[X.shape for X in Xis]}")
    if not 0 < n_state < N:
        raise ValueError(f"n_state: expected 1..{N - 1}, got {n_state}")
    prog = LMIProgram("2D Lyapunov test (30)")
    if block_diagonal:
        prog.symmetric("S1", n_state)
        prog.symmetric("S2", N - n_state)

        def S(v, o):
            return o.block([[v.S1, o.zeros(n_state, N - n_state)], [o.zeros(N - n_state, n_state), v.S2]])
    else:
        prog.symmetric("S", N)

        def S(v, o):
            return v.S
    def at(X: np.ndarray) -> Builder:
        return lambda v, o: o.sym([[-S(v, o), o.mm(o.c(X).T, S(v, o))], [-S(v, o)]])

    for i, X in enumerate(Xis):
        prog.lmi(f"(30) at Xi[{i}]", at(X))
    prog.positive("S > 0", S)
    prog.bound("S <= I", S, 1.0)
    try:
        sol = prog.solve(solver=solver)
    except NOT_CERTIFIED:
        return False, 0.0
    return True, sol.certificate.margin


