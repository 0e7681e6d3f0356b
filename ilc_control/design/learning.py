"""The LMIs of Theorems 2, 3 and 4 for a loop with fixed within-trial gains, and the learning gains
they give: the PD set-point law (23) of the indirect scheme, and the PD part of the direct law (60)
when its within-trial gains are fixed.

A loop is given as an :class:`~ilc_control.laws.causal.UncertainLoop` whose input is what the
learning law updates, as the plant feels it: the paper's delay-free model (11), or the loop that
runs at plant time. The trial-to-trial dynamics are then (28) in both cases.
"""

from __future__ import annotations

import numpy as np

from ..laws.causal import UncertainLoop
from ..lmi import LMIProgram, LMISolution
from ..lmi.program import Builder

__all__ = ["learning_lmi", "learning_gains", "THEOREM"]

THEOREM = {"none": "Theorem 2 (31)", "repetitive": "Theorem 3 (35)", "nonrepetitive": "Theorem 4 (45)"}


def learning_lmi(loop: UncertainLoop, *, disturbance: str, radius: float, w_bound: float) -> LMIProgram:
    """The LMI program of Theorem 2, 3 or 4 for the loop."""
    if disturbance == "none":
        return _theorem2(loop)
    return _theorems34(loop, radius, nonrep=disturbance == "nonrepetitive", w_bound=w_bound)


def learning_gains(loop: UncertainLoop, *, disturbance: str, radius: float, w_bound: float,
                   solver: str) -> tuple[np.ndarray, np.ndarray, LMISolution]:
    """Solve Theorem 2, 3 or 4 for the loop; returns ``(K, K4, solution)``, the law's change being
    ``K e_k(t) + K4 e_k(t + 1)`` (``K = K3 - K4``)."""
    prog = learning_lmi(loop, disturbance=disturbance, radius=radius, w_bound=w_bound)
    sol = prog.solve(minimise=(lambda v, o: v.rho) if disturbance == "nonrepetitive" else None, solver=solver)
    val = sol.values
    if disturbance == "none":
        return val["R1"] @ np.linalg.inv(val["W2"]), val["R2"] @ np.linalg.inv(val["W3"]), sol
    Q4inv = np.linalg.inv(val["Q4"])
    return val["Q1"] @ Q4inv, val["Q2"] @ Q4inv, sol


def _theorem2(loop: UncertainLoop) -> LMIProgram:
    At, BK, Ct = loop.A, loop.Bw, loop.C     # A_hat, B1 K1 (the set-point input), C~
    n2, p = At.shape[0], Ct.shape[0]
    prog = LMIProgram(THEOREM["none"])
    prog.symmetric("W1", n2)
    prog.symmetric("W2", p)
    prog.symmetric("W3", p)
    prog.matrix("R1", p, p)
    prog.matrix("R2", p, p)

    def psi1(v, o):
        AW = o.mm(o.c(At), v.W1)
        B1 = o.mm(o.c(BK), v.R1)
        B0 = o.mm(o.c(BK), v.R2)
        return o.sym([[-v.W1, None, None, AW, B1, B0],
                      [-v.W2, None, None, None, v.W3],
                      [-v.W3, -o.mm(o.c(Ct), AW), -o.mm(o.c(Ct), B1), v.W3 - o.mm(o.c(Ct), B0)],
                      [-v.W1, None, None],
                      [-v.W2, None],
                      [-v.W3]], name="(31)")

    prog.lmi("(31)", psi1)
    for name in ("W1", "W2", "W3"):
        prog.positive(f"{name} > 0", _variable(name))
        # The LMI is homogeneous: normalise.
        prog.bound(f"{name} <= I", _variable(name), 1.0)
    return prog


def _variable(name: str) -> Builder:
    """The builder of one variable: ``fn(v, ops) = v.<name>``."""
    return lambda v, o: getattr(v, name)


def _theorems34(loop: UncertainLoop, radius: float, *, nonrep: bool, w_bound: float) -> LMIProgram:
    # (13)'s blocks from the loop: A_hat, B1 K1, F1 + Fb K~, Fb K1, C~, radius [0; D], Bd_hat
    At, BK, F, FbK, Ct = loop.A, loop.Bw, loop.F, loop.G, loop.C
    D0, Bdh = radius * loop.D0, loop.Bd
    n2, p, nd, q = At.shape[0], Ct.shape[0], Bdh.shape[1], D0.shape[1]
    prog = LMIProgram(THEOREM["nonrepetitive" if nonrep else "repetitive"])
    prog.symmetric("W", n2)
    prog.matrix("Q1", p, p)
    prog.matrix("Q2", p, p)
    prog.symmetric("Q3", p)
    prog.symmetric("Q4", p)
    # At radius 0 the S-procedure rows are dropped (the nominal LMI): their -eps I blocks would
    # still carry F W, whose Schur complement F W W' F' / eps vanishes only as eps grows without
    # bound, and the solver then ends 'unknown' where a small positive radius designs.
    robust = radius > 0
    if robust:
        prog.scalar("eps")
    if nonrep:
        prog.scalar("rho")

    def psi(v, o):
        eps = v.eps if robust else 0.0      # the dropped rows' multiplier
        AW = o.mm(o.c(At), v.W)
        B1 = o.mm(o.c(BK), v.Q1)
        B0 = o.mm(o.c(BK), v.Q2)
        CAW, CB1, CB0 = (o.mm(o.c(Ct), X) for X in (AW, B1, B0))
        FW = o.mm(o.c(F), v.W)
        FQ1 = o.mm(o.c(FbK), v.Q1)
        FQ2 = o.mm(o.c(FbK), v.Q2)
        eD0 = eps * o.c(D0)
        eCD0 = eps * o.c(Ct @ D0)
        I_q = o.eye(q)
        if not nonrep:
            return o.sym(_nominal([[-v.W, None, AW, B1, B0, None, eD0],
                                   [-v.Q4, -CAW, -CB1, v.Q4 - CB0, None, -eCD0],
                                   [-v.W, None, None, FW.T, None],
                                   [-v.Q3, None, FQ1.T, None],
                                   [v.Q3 - v.Q4, FQ2.T, None],
                                   [-eps * I_q, None],
                                   [-eps * I_q]], robust), name="(35)")
        Bd = o.c(Bdh)
        CBd = o.c(Ct @ Bdh)
        return o.sym(_nominal([[-v.W, None, AW, B1, B0, Bd, None, None, eD0],
                               [-v.Q4, -CAW, -CB1, v.Q4 - CB0, -CBd, None, None, -eCD0],
                               [-v.W, None, None, None, -CAW.T, FW.T, None],
                               [-v.Q3, None, None, -CB1.T, FQ1.T, None],
                               [v.Q3 - v.Q4, None, (v.Q4 - CB0).T, FQ2.T, None],
                               [-v.rho * o.eye(nd), -CBd.T, None, None],
                               [-o.eye(p), None, -eCD0],
                               [-eps * I_q, None],
                               [-eps * I_q]], robust), name="(45)")

    prog.lmi("(45)" if nonrep else "(35)", psi)
    prog.positive("W > 0", lambda v, o: v.W)
    prog.positive("Q3 > 0", lambda v, o: v.Q3)
    prog.positive("Q4 > 0", lambda v, o: v.Q4)
    if robust:
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    bound = w_bound if nonrep else 1.0   # (35) is homogeneous: normalise; (45) is not
    prog.bound(f"W <= {bound:g} I", lambda v, o: v.W, bound)
    prog.bound(f"Q4 <= {bound:g} I", lambda v, o: v.Q4, bound)
    return prog


def _nominal(upper: list, robust: bool) -> list:
    """The block rows of (35)/(45) without their last two (the S-procedure's) when not ``robust``."""
    if robust:
        return upper
    return [row[:len(row) - 2] for row in upper[:-2]]
