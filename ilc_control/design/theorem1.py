"""The LMI program of Theorem 1 (14), corrected (ERRATA A1) or as printed, with the structure of
ERRATA A2 that makes the gain recovery (15) exact (see :mod:`ilc_control.design.inner`)."""

from __future__ import annotations

from typing import Any

from ..laws.composite import Composite
from ..lmi import LMIProgram
from ..model import BatchProcess
from .common import W_BOUND
from .structure import OutputStructure

__all__ = ["inner_loop_lmi", "structured_variables", "FORMULATIONS"]

FORMULATIONS = ("corrected", "as_printed")


def structured_variables(prog: LMIProgram, st: OutputStructure, c: Composite, C: Any) -> tuple:
    """Declare the variables of ERRATA A2's structure (W11, W22, P1, M, Z) and return the builders of
    ``W = diag(W11, W22)``, ``P = [P1, -M C]`` and ``R = [[0, Z C], [0, -Z C]]``: one place for the
    structure that makes the gain recovery (15) exact, used by (14) and by its radius program."""
    prog.symmetric("W11", c.n)
    st.declare(prog, "W22_")
    prog.matrix("P1", c.m, c.n)
    prog.matrix("M", c.m, c.p)
    prog.matrix("Z", c.n, c.p)

    def W(v, o):
        return st.W(v, o, "W22_")

    def P(v, o):
        return o.block([[v.P1, -o.mm(v.M, o.c(C))]])

    def R(v, o):
        return st.observer_term(v.Z, o)

    return W, P, R


def inner_loop_lmi(process: BatchProcess, *, radius: float, formulation: str = "corrected",
                   w_bound: float = W_BOUND) -> tuple[LMIProgram, OutputStructure, tuple]:
    """The LMI program of Theorem 1 (robust if ``radius > 0``), with its structure."""
    c = Composite.of(process, radius)
    st = OutputStructure(process.C)
    p, nd, q = c.p, c.nd, c.q
    C = process.C
    robust = radius > 0
    prog = LMIProgram(f"Theorem 1 ({formulation}{', robust' if robust else ', nominal'})")
    W, P, R = structured_variables(prog, st, c, C)
    prog.scalar("rho")
    if robust:
        prog.scalar("eps")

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
