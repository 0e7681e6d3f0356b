"""Theorems 2, 3 and 4: the PD set-point law (23), K3 and K4, for a given inner loop.

The repetitive process is (28); with L, K1, K2 fixed, ``A_tilde = A1 + B1 K~ + L~``
and ``F = F1 + Fb K~`` are numbers, and the LMIs are linear in the rest.

* Theorem 2 (nominal, (31)): ``W1, W2, W3 > 0``, ``R1 = K W2``, ``R2 = K4 W3``.
* Theorem 3 (uncertainty, repetitive disturbance, (35)) and Theorem 4 (uncertainty,
  non-repetitive disturbance, H-infinity level gamma, (45)): ``W > 0`` a full symmetric
  matrix (ERRATA A3: a strictly diagonal W is infeasible on the case study),
  ``Q1 = K Q4``, ``Q2 = K4 Q4`` free, ``Q3, Q4 > 0`` with ``Q3 = P2^-1 P1 P2^-1``
  (ERRATA A6).

The LMIs are symmetric under flipping the sign of the variable multiplying e_k(t-1)
(R1 or Q1), so interior-point solvers return ``K = K3 - K4 = 0`` to round-off
(ERRATA A9): the paper's K3 ~ K4 is this property.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import as_positive_float, choice
from ..laws import MODELS, IndirectLaw, InnerLaw, as_law
from ..laws.causal import UncertainLoop
from ..lmi import LMIProgram
from ..lmi.program import Builder
from ..model import DISTURBANCE_KINDS, BatchProcess
from .common import W_BOUND, check_process, ilc_design, ilc_radius, recorded
from .result import Design

__all__ = ["design_indirect_ilc", "indirect_ilc_lmi"]

_THEOREM = {"none": "Theorem 2 (31)", "repetitive": "Theorem 3 (35)", "nonrepetitive": "Theorem 4 (45)"}


def indirect_ilc_lmi(process: BatchProcess, inner: InnerLaw, *, disturbance: str, radius: float,
                     w_bound: float = W_BOUND, model: str = "delay_free") -> tuple[LMIProgram, np.ndarray]:
    """The LMI program of Theorem 2, 3 or 4 for a fixed inner law; also returns ``A_tilde``.

    ``model="delay_free"`` poses it on the paper's (11); ``"causal"`` on the loop that runs, at
    plant time (:func:`ilc_control.laws.causal.plant_time_loop`): the same blocks with the
    matrices of the causal loop, whose repetitive process has the form (28).
    """
    loop = inner.uncertain_loop(process, model, "plant")
    if disturbance == "none":
        return _theorem2(loop), loop.A
    return _theorems34(loop, radius, nonrep=disturbance == "nonrepetitive", w_bound=w_bound), loop.A


def _theorem2(loop: UncertainLoop) -> LMIProgram:
    At, BK, Ct = loop.A, loop.Bw, loop.C     # A_hat, B1 K1 (the set-point input), C~
    n2, p = At.shape[0], Ct.shape[0]
    prog = LMIProgram(_THEOREM["none"])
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
    prog = LMIProgram(_THEOREM["nonrepetitive" if nonrep else "repetitive"])
    prog.symmetric("W", n2)
    prog.matrix("Q1", p, p)
    prog.matrix("Q2", p, p)
    prog.symmetric("Q3", p)
    prog.symmetric("Q4", p)
    prog.scalar("eps")
    if nonrep:
        prog.scalar("rho")

    def psi(v, o):
        AW = o.mm(o.c(At), v.W)
        B1 = o.mm(o.c(BK), v.Q1)
        B0 = o.mm(o.c(BK), v.Q2)
        CAW, CB1, CB0 = (o.mm(o.c(Ct), X) for X in (AW, B1, B0))
        FW = o.mm(o.c(F), v.W)
        FQ1 = o.mm(o.c(FbK), v.Q1)
        FQ2 = o.mm(o.c(FbK), v.Q2)
        eD0 = v.eps * o.c(D0)
        eCD0 = v.eps * o.c(Ct @ D0)
        I_q = o.eye(q)
        if not nonrep:
            return o.sym([[-v.W, None, AW, B1, B0, None, eD0],
                          [-v.Q4, -CAW, -CB1, v.Q4 - CB0, None, -eCD0],
                          [-v.W, None, None, FW.T, None],
                          [-v.Q3, None, FQ1.T, None],
                          [v.Q3 - v.Q4, FQ2.T, None],
                          [-v.eps * I_q, None],
                          [-v.eps * I_q]], name="(35)")
        Bd = o.c(Bdh)
        CBd = o.c(Ct @ Bdh)
        return o.sym([[-v.W, None, AW, B1, B0, Bd, None, None, eD0],
                      [-v.Q4, -CAW, -CB1, v.Q4 - CB0, -CBd, None, None, -eCD0],
                      [-v.W, None, None, None, -CAW.T, FW.T, None],
                      [-v.Q3, None, None, -CB1.T, FQ1.T, None],
                      [v.Q3 - v.Q4, None, (v.Q4 - CB0).T, FQ2.T, None],
                      [-v.rho * o.eye(nd), -CBd.T, None, None],
                      [-o.eye(p), None, -eCD0],
                      [-v.eps * I_q, None],
                      [-v.eps * I_q]], name="(45)")

    prog.lmi("(45)" if nonrep else "(35)", psi)
    prog.positive("W > 0", lambda v, o: v.W)
    prog.positive("Q3 > 0", lambda v, o: v.Q3)
    prog.positive("Q4 > 0", lambda v, o: v.Q4)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    bound = w_bound if nonrep else 1.0   # (35) is homogeneous: normalise; (45) is not
    prog.bound(f"W <= {bound:g} I", lambda v, o: v.W, bound)
    prog.bound(f"Q4 <= {bound:g} I", lambda v, o: v.Q4, bound)
    return prog


@recorded
def design_indirect_ilc(process: BatchProcess, inner: Any, *, disturbance: str = "none",
                        radius: float | None = None, model: str = "causal", w_bound: float = W_BOUND,
                        solver: str = "cvxopt") -> Design:
    """Design K3, K4 of the PD law (23) for a given inner loop (L, K1, K2).

    Parameters
    ----------
    process : BatchProcess
    inner : InnerLaw, IndirectLaw, or a design result carrying one
        Supplies L, K1, K2 (Theorem 1, or the paper's published values).
    disturbance : {"none", "repetitive", "nonrepetitive"}
        Theorem 2 (nominal), Theorem 3 (uncertainty, repetitive disturbance) or
        Theorem 4 (uncertainty, non-repetitive disturbance, minimising gamma).
    radius : float, optional
        Uncertainty radius for Theorems 3-4 (default: the inner design's radius, else the
        process's own, ERRATA A10).
    model : {"causal", "delay_free"}
        ``"causal"`` (default): the LMIs posed on the repetitive process of the loop that runs,
        with the true delay (at plant time the set-point law acts tau samples ahead);
        ``"delay_free"``: on the paper's (28) (the reproduction's).

    Returns
    -------
    Design
        ``law`` is an :class:`ilc_control.IndirectLaw`; ``gamma`` is Theorem 4's certified
        H-infinity level (None for Theorems 2-3); ``analysis`` the independent
        :func:`stability_along_trial` report of the gains.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding()
    >>> inner = ilc.design_inner_loop(proc, robust=False, model="delay_free")
    >>> pd = ilc.design_indirect_ilc(proc, inner, model="delay_free")
    >>> pd.analysis.stable
    True
    """
    check_process(process)
    choice("disturbance", disturbance, DISTURBANCE_KINDS)
    choice("model", model, MODELS)
    w_bound = as_positive_float("w_bound", w_bound)
    inner_law = as_law(inner, InnerLaw, "inner").check(process)
    if isinstance(inner_law, IndirectLaw):
        inner_law = inner_law.inner
    if radius is None and disturbance != "none" and getattr(inner, "law", None) is not None:
        radius = getattr(inner, "radius", None) or None    # the inner design's own radius
    r = ilc_radius(process, disturbance, radius, "Theorem 2 is nominal; for uncertainty use"
                   " disturbance='repetitive' (Theorem 3) or 'nonrepetitive' (Theorem 4)")
    prog, _ = indirect_ilc_lmi(process, inner_law, disturbance=disturbance, radius=r, w_bound=w_bound, model=model)
    nonrep = disturbance == "nonrepetitive"
    sol = prog.solve(minimise=(lambda v, o: v.rho) if nonrep else None, solver=solver)
    val = sol.values
    if disturbance == "none":
        K = val["R1"] @ np.linalg.inv(val["W2"])
        K4 = val["R2"] @ np.linalg.inv(val["W3"])
    else:
        Q4inv = np.linalg.inv(val["Q4"])
        K = val["Q1"] @ Q4inv
        K4 = val["Q2"] @ Q4inv
    law = IndirectLaw(inner_law.L, inner_law.K1, inner_law.K2, K + K4, K4, structure=inner_law.structure,
                      source=f"designed: Theorem 1 + {_THEOREM[disturbance]}"
                             f"{' on the loop that runs' if model == 'causal' else ''}, radius {r:g}")
    return ilc_design(process, law, sol, lmi=_THEOREM[disturbance] + (", causal loop" if model == "causal" else ""),
                      radius=r, disturbance=disturbance, level="gamma", model=model)
