"""The LMIs of the certificates for the loop that runs (see :mod:`ilc_control.analysis.robust`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import InfeasibleDesignError
from ..laws.causal import UncertainLoop
from ..lmi import LMIProgram
from .stability import analyse_xi

__all__ = ["robust_stability_lmi", "trial_lmi", "P_BOUND"]

#: bound on Q = P^-1 in the H-infinity LMI (not homogeneous), as W <= 1e4 I in Theorem 1 (ERRATA A9)
P_BOUND = 1e4


# -- the systems ------------------------------------------------------------------------------

def _trial_measure(Xi: np.ndarray, n_state: int, frequencies: int) -> float:
    pt = analyse_xi(Xi[:n_state, :n_state], Xi[:n_state, n_state:], Xi[n_state:, :n_state],
                    Xi[n_state:, n_state:], frequencies=frequencies)
    return max(pt.state_radius, pt.pass_radius, pt.max_rho_G)


def _radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


# -- the LMIs ---------------------------------------------------------------------------------

def robust_stability_lmi(loop: UncertainLoop, radius: float, *, hinf: bool | str = False) -> LMIProgram:
    """Quadratic stability of ``A + D0 Delta F``, ``||Delta|| <= radius``; with ``hinf`` also the level d -> y.

    Stability: ``P > 0``, ``eps > 0``, ``[[-P + eps F'F, 0, A'P], [0, -eps I, r D0'P], [PA, r PD0, -P]] < 0``.
    The level (``hinf="primal"``) adds ``C'C`` and the disturbance column to the stability LMI; in
    dual variables ``Q = P^-1`` (``hinf="dual"`` or True), the form of Theorem 1 (14) with the gains
    fixed, it is better conditioned for some loops and worse for others:
    ``[[-Q, AQ, Bd, 0, eps r D0], [., -Q, 0, QC', QF'], [., ., -rho I, 0, 0], [., ., ., -I, 0], [., eps]]``.
    """
    A, D0, F, Bd, C = loop.A, radius * loop.D0, loop.F, loop.Bd, loop.C
    N, q, nd, p = A.shape[0], D0.shape[1], Bd.shape[1], C.shape[0]
    prog = LMIProgram("robust stability of the causal loop" + (" with H-infinity level" if hinf else ""))
    prog.symmetric("P", N)
    prog.scalar("eps")
    if not hinf:
        def lmi(v, o):
            PA, PD = o.mm(v.P, o.c(A)), o.mm(v.P, o.c(D0))
            return o.sym([[-v.P + v.eps * o.c(F.T @ F), None, PA.T], [-v.eps * o.eye(q), PD.T], [-v.P]],
                         name="robust stability")

        prog.lmi("robust stability", lmi)
        prog.positive("P > 0", lambda v, o: v.P)
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
        prog.bound("P <= I", lambda v, o: v.P, 1.0)        # homogeneous: normalise
        return prog
    prog.scalar("rho")
    if hinf == "primal":
        def primal(v, o):
            top = -v.P + v.eps * o.c(F.T @ F) + o.c(C.T @ C)
            PA, PD, PB = o.mm(v.P, o.c(A)), o.mm(v.P, o.c(D0)), o.mm(v.P, o.c(Bd))
            return o.sym([[top, None, None, PA.T], [-v.eps * o.eye(q), None, PD.T],
                          [-v.rho * o.eye(nd), PB.T], [-v.P]], name="bounded real lemma")

        prog.lmi("bounded real lemma", primal)
        prog.positive("P > 0", lambda v, o: v.P)
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
        prog.bound("P <= 1e8 I", lambda v, o: v.P, 1e8)
        return prog

    def brl(v, o):
        Q = v.P                                             # here P stands for Q = P^-1
        return o.sym([[-Q, o.mm(o.c(A), Q), o.c(Bd), None, v.eps * o.c(D0)],
                      [-Q, None, o.mm(Q, o.c(C.T)), o.mm(Q, o.c(F.T))],
                      [-v.rho * o.eye(nd), None, None],
                      [-o.eye(p), None],
                      [-v.eps * o.eye(q)]], name="bounded real lemma")

    prog.lmi("bounded real lemma", brl)
    prog.positive("Q > 0", lambda v, o: v.P)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound(f"Q <= {P_BOUND:g} I", lambda v, o: v.P, P_BOUND)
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


