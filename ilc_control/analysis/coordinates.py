"""Changes of coordinates a solver breakdown is retried in: a similarity leaves a loop's quadratic
stability and H-infinity level the same problem, better conditioned (see
:func:`~ilc_control.analysis.causal_lmis.solve_balanced`)."""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import matrix_balance

from ..laws.causal import UncertainLoop

__all__ = ["LYAPUNOV_COND", "balanced", "lyapunov_coordinates"]

#: the largest condition number of the change to Lyapunov coordinates: its rounding (about 1e-16 times
#: this, relative) stays far below the certificates' margin (1e-7 absolute on entries of order one)
LYAPUNOV_COND = 1e6


def _lyapunov_factor(A: np.ndarray) -> np.ndarray | None:
    """``R`` upper triangular with ``R^T R = P``, ``A^T P A - P = -I``; None if ``A`` is not stable or ``R``
    too badly conditioned to move a loop exactly enough."""
    from scipy.linalg import cholesky, solve_discrete_lyapunov

    if np.max(np.abs(np.linalg.eigvals(A))) >= 1:
        return None
    P = solve_discrete_lyapunov(A.T, np.eye(A.shape[0]))
    try:
        R = cholesky((P + P.T) / 2, lower=False)
    except np.linalg.LinAlgError:
        return None
    return R if np.isfinite(R).all() and np.linalg.cond(R) <= LYAPUNOV_COND else None


def lyapunov_coordinates(loop: UncertainLoop, R: np.ndarray | None = None) -> UncertainLoop | None:
    """The loop in the coordinates ``z' = R z``, ``R^T R = P`` the nominal Lyapunov matrix
    (``A^T P A - P = -I``), or the given ``R``: there ``A' = R A R^-1`` has norm below 1, however far ``A``
    is from normal. None where the nominal loop is not stable (no such ``P``) or ``R`` has a condition
    number above :data:`LYAPUNOV_COND`."""
    R = _lyapunov_factor(loop.A) if R is None else R
    if R is None:
        return None

    def right(M: np.ndarray) -> np.ndarray:          # M R^-1, by a triangular solve
        return np.linalg.solve(R.T, M.T).T

    return dataclasses.replace(loop, A=right(R @ loop.A), Bw=R @ loop.Bw, Bd=R @ loop.Bd, C=right(loop.C),
                               D0=R @ loop.D0, F=right(loop.F), Cv=right(loop.Cv))


def balanced(loop: UncertainLoop, scale: np.ndarray | None = None) -> UncertainLoop:
    """The same loop in the coordinates ``z = T z'``, ``T = diag(s)`` the balancing of ``A`` (powers of 2), or
    ``s = scale`` (one scaling for the loops of one state space)."""
    s = matrix_balance(loop.A, permute=False, separate=True)[1][0] if scale is None else np.asarray(scale)
    Ti = (1.0 / s)[:, None]
    return dataclasses.replace(loop, A=Ti * loop.A * s, Bw=Ti * loop.Bw, Bd=Ti * loop.Bd, C=loop.C * s,
                               D0=Ti * loop.D0, F=loop.F * s, Cv=loop.Cv * s)
