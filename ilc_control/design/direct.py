"""The direct-type law (60): (66) nominal, (68) uncertainty + repetitive disturbance,
(70) uncertainty + non-repetitive disturbance (minimising gamma_d).

All of Ld, Kd1, Kd2, Kd3 are designed at once. Gain recovery is exact through the
structure of ERRATA A2: ``W1 = diag(W11, W22)`` with ``C W22 = N C``,
``Z = [Z1, 0]``, ``Rd = [[0, Y C], [0, -Y C]]``; ``Kd1 = Z1 W11^-1``, ``Ld = Y N^-1``,
``Kd = G1 W2^-1``, ``Kd3 = G2 W3^-1``, ``Kd2 = Kd + Kd3``. (68) and (70) are built with
the corrections of ERRATA A7 (``F1 W1``; ``-eps C~ D0``; ``(F1 W1 + Fb Z)^T``).
"""

from __future__ import annotations

import numpy as np

from .._progress import long_running
from .._validation import as_positive_float, choice
from ..laws import MODELS, DirectLaw
from ..laws.causal import learning_loop
from ..laws.composite import Composite
from ..lmi import LMIProgram, NumericOps
from ..model import DISTURBANCE_KINDS, BatchProcess
from .common import W_BOUND, check_process, ilc_design, ilc_radius, recorded
from .learning import THEOREM, learning_gains
from .optimal_gains import check_objective, objective_design
from .result import Design
from .structure import OutputStructure

__all__ = ["design_direct_ilc", "direct_ilc_lmi"]

_LMI = {"none": "(66)", "repetitive": "(68)", "nonrepetitive": "(70)"}


def direct_ilc_lmi(process: BatchProcess, *, disturbance: str, radius: float,
                   w_bound: float = W_BOUND) -> tuple[LMIProgram, OutputStructure, tuple]:
    """The LMI program of (66), (68) or (70), its variable structure and the structured W1, Z, Rd."""
    # Over 60 lines on purpose: the three LMIs share their blocks, and keeping the block
    # layout of (66)/(68)/(70) in one place lets it be read against the paper line by line.
    c = Composite.of(process, radius)
    st = OutputStructure(process.C)
    n, m, p, nd, q = c.n, c.m, c.p, c.nd, c.q
    Ct = c.Ct
    robust = disturbance != "none" and radius > 0
    nonrep = disturbance == "nonrepetitive"
    prog = LMIProgram(_LMI[disturbance])
    prog.symmetric("W11", n)
    st.declare(prog, "W22_")
    prog.symmetric("W2", p)
    prog.symmetric("W3", p)
    prog.matrix("Z1", m, n)
    prog.matrix("Yd", n, p)
    prog.matrix("G1", m, p)
    prog.matrix("G2", m, p)
    if robust:
        prog.scalar("eps")
    if nonrep:
        prog.scalar("rho")

    def W1(v, o):
        return st.W(v, o, "W22_")

    def Zf(v, o):
        return o.block([[v.Z1, o.zeros(m, n)]])

    def Rd(v, o):
        return st.observer_term(v.Yd, o)

    def big(v, o):
        W = W1(v, o)
        AW = o.mm(o.c(c.A1), W) + o.mm(o.c(c.B1), Zf(v, o)) + Rd(v, o)
        BG1 = o.mm(o.c(c.B1), v.G1)
        BG2 = o.mm(o.c(c.B1), v.G2)
        CAW, CBG1, CBG2 = (o.mm(o.c(Ct), X) for X in (AW, BG1, BG2))
        rows = [[-W, None, None, AW, BG1, BG2],
                [-v.W2, None, None, None, v.W3],
                [-v.W3, -CAW, -CBG1, v.W3 - CBG2],
                [-W, None, None],
                [-v.W2, None],
                [-v.W3]]
        extra = []   # further block columns, per row, then the new diagonal rows
        if nonrep:
            Bd, CBd = o.c(c.Bdh), o.c(Ct @ c.Bdh)
            cols = [[Bd, None], [None, None], [-CBd, None],
                    [None, -CAW.T], [None, -CBG1.T], [None, (v.W3 - CBG2).T]]
            for r, add in zip(rows, cols):
                r.extend(add)
            extra = [[-v.rho * o.eye(nd), -CBd.T], [-o.eye(p)]]
        if robust:
            eD0, eCD0 = v.eps * o.c(c.D0), v.eps * o.c(Ct @ c.D0)
            FW = o.mm(o.c(c.F1), W) + o.mm(o.c(c.Fb), Zf(v, o))
            cols = [[None, eD0], [None, None], [None, -eCD0],
                    [FW.T, None], [o.mm(o.c(c.Fb), v.G1).T, None], [o.mm(o.c(c.Fb), v.G2).T, None]]
            for r, add in zip(rows, cols):
                r.extend(add)
            if nonrep:
                extra[0].extend([None, None])
                extra[1].extend([None, -eCD0])
            extra += [[-v.eps * o.eye(q), None], [-v.eps * o.eye(q)]]
        return o.sym(rows + extra, name=_LMI[disturbance])

    prog.lmi(_LMI[disturbance], big)
    prog.positive("W1 > 0", W1)
    prog.positive("W2 > 0", lambda v, o: v.W2)
    prog.positive("W3 > 0", lambda v, o: v.W3)
    if robust:
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    bound = w_bound if nonrep else 1.0   # (66) and (68) are homogeneous: normalise
    for name, fn in (("W1", W1), ("W2", lambda v, o: v.W2), ("W3", lambda v, o: v.W3)):
        prog.bound(f"{name} <= {bound:g} I", fn, bound)
    return prog, st, (W1, Zf, Rd)


@recorded
@long_running("design_direct_ilc")
def design_direct_ilc(process: BatchProcess, *, disturbance: str = "none", radius: float | None = None,
                      model: str = "causal", w_bound: float = W_BOUND, solver: str = "cvxopt",
                      objective: str = "feasible") -> Design:
    """Design the direct-type law (60) by (66), (68) or (70).

    Parameters
    ----------
    process : BatchProcess
    disturbance : {"none", "repetitive", "nonrepetitive"}
        (66) nominal, (68) uncertainty with a repetitive disturbance, (70) uncertainty with
        a non-repetitive disturbance, minimising gamma_d.
    radius : float, optional
        Uncertainty radius for (68)/(70) (default the process's own).
    model : {"causal", "delay_free"}
        ``"delay_free"``: the paper's joint design of all four gains on its delay-free model (61)
        (the reproduction's). ``"causal"`` (default): the observer and state feedback ``Ld, Kd1``
        of that joint design, then ``Kd2, Kd3`` designed again on the repetitive process of the
        loop that runs (Theorem 2, 3 or 4 with the within-trial gains fixed); the joint LMI has
        no convex form on the delayed loop. The certificate is the second LMI's.
    objective : {"feasible", "rate", "nominal_rate", "radius"}
        As in :func:`design_indirect_ilc`: the objectives keep ``Ld, Kd1`` of the joint
        design ((66) for "none", (68) otherwise) and choose ``Kd2, Kd3`` on the chosen model for the
        fastest certified rate (over the ball, or of the model with the ball stable along the
        trial), or for the largest certified radius.

    Returns
    -------
    Design
        ``law`` is an :class:`ilc_control.DirectLaw`; ``gamma`` is gamma_d for (70) (or
        Theorem 4's level on the loop that runs).

    Examples
    --------
    >>> import ilc_control as ilc
    >>> d = ilc.design_direct_ilc(ilc.cases.injection_molding(), model="delay_free")
    >>> d.analysis.nominal.stable and d.certificate.holds
    True
    """
    check_process(process)
    choice("disturbance", disturbance, DISTURBANCE_KINDS)
    choice("model", model, MODELS)
    w_bound = as_positive_float("w_bound", w_bound)
    objective = check_objective(objective, disturbance, radius)
    r = ilc_radius(process, disturbance, radius,
                   "(66) is nominal; for uncertainty use disturbance='repetitive' (68) or 'nonrepetitive' (70)")
    prog, st, (W1f, Zf, Rdf) = direct_ilc_lmi(process, disturbance=disturbance, radius=r, w_bound=w_bound)
    nonrep = disturbance == "nonrepetitive"
    sol = prog.solve(minimise=(lambda v, o: v.rho) if nonrep else None, solver=solver)
    val = sol.values
    C = process.C
    Kd = val["G1"] @ np.linalg.inv(val["W2"])
    Kd3 = val["G2"] @ np.linalg.inv(val["W3"])
    law = DirectLaw(Ld=val["Yd"] @ np.linalg.inv(st.N(val, "W22_")),
                    Kd1=np.linalg.solve(val["W11"].T, val["Z1"].T).T, Kd2=Kd + Kd3, Kd3=Kd3,
                    source=f"designed: {_LMI[disturbance]}, radius {r:g}")
    o = NumericOps()
    v = prog.numeric(val)
    Winv = np.linalg.inv(W1f(v, o))
    Kt, Lt = law.Ktilde(C), law.Ltilde(C)
    rec = max(np.max(np.abs(Zf(v, o) @ Winv - Kt)), np.max(np.abs(Rdf(v, o) @ Winv - Lt)))
    rec /= max(1.0, np.max(np.abs(law.Kd1)), np.max(np.abs(law.Ld @ C)))
    exact = rec < max(1e-10, 1e-15 * float(np.linalg.cond(W1f(v, o))))
    if not exact:       # judged by what matters: the LMI re-evaluated with the recovered gains holds
        rebuilt = {**val, "Z1": law.Kd1 @ val["W11"], "Yd": law.Ld @ st.N(val, "W22_")}
        exact = prog.certify(rebuilt, sol.certificate.margin).holds
    checks, measures = {"recovery exact": bool(exact)}, {"recovery_error": float(rec)}
    if objective != "feasible":
        # Ld, Kd1 of the joint design kept (W = I, Kp = Kd1); Kd2, Kd3 for the objective
        return objective_design(process, law, objective, r, model, solver, checks=checks, measures=measures)
    if model == "delay_free":
        return ilc_design(process, law, sol, lmi=_LMI[disturbance], radius=r, disturbance=disturbance,
                          level="gamma_d", checks=checks, measures=measures)
    # the learning gains again, on the loop that runs (Ld, Kd1 fixed: W = I, Kp = Kd1)
    Kd, Kd3, sol = learning_gains(learning_loop(law, process, "causal"), disturbance=disturbance,
                                  radius=r, w_bound=w_bound, solver=solver)
    law = DirectLaw(Ld=law.Ld, Kd1=law.Kd1, Kd2=Kd + Kd3, Kd3=Kd3,
                    source=f"designed: {_LMI[disturbance]} for Ld, Kd1; {THEOREM[disturbance]} on the loop that runs"
                           f" for Kd2, Kd3, radius {r:g}")
    return ilc_design(process, law, sol, lmi=f"{_LMI[disturbance]} + {THEOREM[disturbance]}, causal loop", radius=r,
                      disturbance=disturbance, level="gamma", checks=checks, measures=measures, model="causal")

