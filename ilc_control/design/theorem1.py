"""The LMI program of Theorem 1 (14), corrected (ERRATA A1) or as printed, with the structure of
ERRATA A2 that makes the gain recovery (15) exact (see :mod:`ilc_control.design.inner`)."""

from __future__ import annotations

from ..laws.composite import Composite
from ..lmi import LMIProgram
from ..model import BatchProcess
from .common import W_BOUND
from .structure import OutputStructure

__all__ = ["inner_loop_lmi", "FORMULATIONS"]

FORMULATIONS = ("corrected", "as_printed")


def inner_loop_lmi(process: BatchProcess, *, radius: float, formulation: str = "corrected",
                   w_bound: float = W_BOUND) -> tuple[LMIProgram, OutputStructure, tuple]:
    """The LMI program of Theorem 1 (robust if ``radius > 0``), with its structure."""
    c = Composite.of(process, radius)
    st = OutputStructure(process.C)
    n, m, p, nd, q = c.n, c.m, c.p, c.nd, c.q
    C = process.C
    robust = radius > 0
    prog = LMIProgram(f"Theorem 1 ({formulation}{', robust' if robust else ', nominal'})")
    prog.symmetric("W11", n)
    st.declare(prog, "W22_")
    prog.matrix("P1", m, n)
    prog.matrix("M", m, p)
    prog.matrix("Z", n, p)
    prog.scalar("rho")
    if robust:
        prog.scalar("eps")

    def W(v, o):
        return st.W(v, o, "W22_")

    def P(v, o):
        return o.block([[v.P1, -o.mm(v.M, o.c(C))]])

    def R(v, o):
        return st.observer_term(v.Z, o)

    def big(v, o):
        Wv = W(v, o)
        AW = o.mm(o.c(c.A1), Wv) + o.mm(o.c(c.B1), P(v, o)) + R(v, o)
        WCt = o.c(c.Ct.T) if formulation == "as_printed" else o.mm(Wv, o.c(c.Ct.T))
        if not robust:
            return o.sym([[-Wv, AW, o.c(c.Bdh), None],
                          [-Wv, None, WCt],
                          [-v.rho * o.eye(nd), None],
                          [-o.eye(p)]], name="(14)")
        FW = o.mm(o.c(c.F1), Wv) + o.mm(o.c(c.Fb), P(v, o))
        return o.sym([[-Wv, AW, o.c(c.Bdh), None, None, v.eps * o.c(c.D0)],
                      [-Wv, None, WCt, FW.T, None],
                      [-v.rho * o.eye(nd), None, None, None],
                      [-o.eye(p), None, None],
                      [-v.eps * o.eye(q), None],
                      [-v.eps * o.eye(q)]], name="(14)")

    prog.lmi("(14)" if robust else "(14) with Delta = 0", big)
    prog.positive("W > 0", W)
    if robust:
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound(f"W <= {w_bound:g} I", W, w_bound)
    return prog, st, (W, P, R)
