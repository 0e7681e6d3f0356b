"""The LMIs of the certificates for the loop that runs (see :mod:`ilc_control.analysis.robust`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import InfeasibleDesignError
from ..laws.causal import UncertainLoop
from ..lmi import LMIProgram
from .stability import analyse_xi

__all__ = ["trial_process", "robust_stability_lmi", "trial_lmi", "P_BOUND"]

#: bound on P in the H-infinity LMI (it is not homogeneous; the case study's P stays far below)
P_BOUND = 1e8


# -- the systems ------------------------------------------------------------------------------

def trial_process(loop: UncertainLoop, K: np.ndarray, K4: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                             np.ndarray, int]:
    """The repetitive process (28) of a loop at plant time: ``Xi(Delta) = Xi0 + E Delta H``.

    The set-point (or feed-forward) change of trial k+1 is ``K e_k(t) + K4 e_k(t+1)``; the
    pass profile is the error shifted by one sample, as in the paper's (26)-(28). Returns
    ``(Xi0, E, H, n_state)`` with ``n_state`` the size of ``[delta xi; e_k(t-1)]``.
    """
    A, Bw, C, D0, F, G = loop.A, loop.Bw, loop.C, loop.D0, loop.F, loop.G
    N, p = A.shape[0], C.shape[0]
    Z = np.zeros
    Xi0 = np.block([[A, Bw @ K, Bw @ K4],
                    [Z((p, N)), Z((p, p)), np.eye(p)],
                    [-C @ A, -C @ Bw @ K, np.eye(p) - C @ Bw @ K4]])
    E = np.vstack([D0, Z((p, D0.shape[1])), -C @ D0])
    H = np.hstack([F, G @ K, G @ K4])
    return Xi0, E, H, N + p


def _trial_measure(Xi: np.ndarray, n_state: int, frequencies: int) -> float:
    pt = analyse_xi(Xi[:n_state, :n_state], Xi[:n_state, n_state:], Xi[n_state:, :n_state],
                    Xi[n_state:, n_state:], frequencies=frequencies)
    return max(pt.state_radius, pt.pass_radius, pt.max_rho_G)


def _radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


# -- the LMIs ---------------------------------------------------------------------------------

def robust_stability_lmi(loop: UncertainLoop, radius: float, *, hinf: bool = False) -> LMIProgram:
    """Quadratic stability of ``A + D0 Delta F``, ``||Delta|| <= radius``; with ``hinf`` also the level d -> y."""
    A, D0, F, Bd, C = loop.A, radius * loop.D0, loop.F, loop.Bd, loop.C
    N, q, nd, p = A.shape[0], D0.shape[1], Bd.shape[1], C.shape[0]
    prog = LMIProgram("robust stability of the causal loop" + (" with H-infinity level" if hinf else ""))
    prog.symmetric("P", N)
    prog.scalar("eps")
    if hinf:
        prog.scalar("rho")

    def lmi(v, o):
        FF = o.c(F.T @ F)
        top = -v.P + v.eps * FF + (o.c(C.T @ C) if hinf else o.zeros(N, N))
        PA, PD = o.mm(v.P, o.c(A)), o.mm(v.P, o.c(D0))
        if not hinf:
            return o.sym([[top, None, PA.T], [-v.eps * o.eye(q), PD.T], [-v.P]], name="robust stability")
        PB = o.mm(v.P, o.c(Bd))
        return o.sym([[top, None, None, PA.T], [-v.eps * o.eye(q), None, PD.T],
                      [-v.rho * o.eye(nd), PB.T], [-v.P]], name="bounded real lemma")

    prog.lmi("robust stability" if not hinf else "bounded real lemma", lmi)
    prog.positive("P > 0", lambda v, o: v.P)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    bound = P_BOUND if hinf else 1.0          # stability alone is homogeneous: normalise
    prog.bound(f"P <= {bound:g} I", lambda v, o: v.P, bound)
    return prog


def trial_lmi(Xi0: np.ndarray, E: np.ndarray, H: np.ndarray, n_state: int, radius: float) -> LMIProgram:
    """(30) with ``S = diag(S_state, S_pass)`` for every ``Xi0 + E Delta H``, ``||Delta|| <= radius``."""
    Nx = Xi0.shape[0]
    q = E.shape[1]
    E = radius * E
    prog = LMIProgram("stability along the trial of the causal loop (30)")
    prog.symmetric("S1", n_state)
    prog.symmetric("S2", Nx - n_state)

    def S(v, o):
        return o.block([[v.S1, o.zeros(n_state, Nx - n_state)], [o.zeros(Nx - n_state, n_state), v.S2]])

    def lmi(v, o):
        Sv = S(v, o)
        return o.sym([[-Sv + v.eps * o.c(H.T @ H), None, o.mm(Sv, o.c(Xi0)).T],
                      [-v.eps * o.eye(q), o.mm(Sv, o.c(E)).T],
                      [-Sv]], name="(30)")

    prog.scalar("eps")
    prog.lmi("(30) over the ball", lmi)
    prog.positive("S > 0", S)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound("S <= I", S, 1.0)
    return prog


def _solve(prog: LMIProgram, **kwargs: Any) -> Any:
    try:
        return prog.solve(**kwargs)
    except InfeasibleDesignError:
        return None


