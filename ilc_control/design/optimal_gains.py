"""Learning gains designed for an objective: the fastest certified rate, or the largest certified
radius, on a loop with fixed within-trial gains.

Theorems 2-4 are feasibility problems: the solver returns a cautious interior point and nothing
asks for speed. Here the along-the-trial condition of the loop's repetitive process (28),
``Xi = Xi_a + B [K K4] J`` (:func:`ilc_control.laws.repetitive.trial_process`), is posed in its
dual with ``W = S^-1 = diag(W_x, W_e, W_p)`` (state, last error, pass profile), ``R1 = K W_e``,
``R2 = K4 W_p``, and the pass block asked to shrink by ``lam^2`` (:mod:`ilc_control.analysis.rate`):

    [[-diag(W_x, W_e, lam^2 W_p), (Xi W)',             (H W)'],
     [Xi W,                       -W + eps r^2 E E',   0     ],
     [H W,                        0,                   -eps I]]  < 0

(Schur complement, congruence by ``diag(W, I)``, Petersen's lemma for every ``||Delta|| <= r``).
It is linear in ``(W, R1, R2, eps)`` for fixed ``lam`` and ``r``:

* ``objective="rate"``: the smallest ``lam`` by bisection (feasibility is monotone in ``lam``);
* ``objective="nominal_rate"``: the smallest ``lam`` of the model (``Delta = 0``) with stability along
  the trial (``lam = 1``) for every ``||Delta|| <= r`` in the same ``(W, R1, R2)``: one Lyapunov
  matrix for both LMIs keeps them linear in the gains (the usual multi-objective price). The
  worst case only has to stay stable, not contract fast, so the gains may learn faster where the
  model is right, which is where most plants in the ball are;
* ``objective="radius"``: at ``lam = 1`` the LMI is homogeneous, so with ``eps = 1`` the radius
  enters as ``s = r^2`` and one SDP gives the largest; the gains are then those of the fastest
  rate just inside it.

Every solution is re-checked in numpy by :class:`~ilc_control.lmi.LMIProgram`; the designs built
on it are certified again by the certificate's own LMI (:func:`~ilc_control.certify`,
:func:`~ilc_control.certified_rate`), which is independent of this one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..analysis import certified_radius, certified_rate
from ..analysis.causal_lmis import RADIUS_BOUND, S_CAP
from ..analysis.radii import Optimum, radius_optimum
from ..analysis.rate import rate_bisection, rate_certificate
from ..exceptions import NOT_CERTIFIED, InfeasibleDesignError, NumericalFailureError, Status
from ..laws import DirectLaw, IndirectLaw
from ..laws.causal import UncertainLoop, learning_loop
from ..lmi import LMIProgram, LMISolution
from .common import ilc_design
from .objectives import LEARNING, check_objective_name

__all__ = ["OBJECTIVES", "rate_design_lmi", "nominal_rate_design_lmi", "radius_design_lmi", "fastest_gains",
           "widest_radius", "objective_gains", "rate_checks", "with_learning_gains", "objective_design"]

OBJECTIVES = LEARNING        # the learning designs' part of the vocabulary (ilc_control.design.objectives)
#: the absolute accuracy of a designed rate (its bisection's); 5e-3 moves the trials a rate implies
#: by under 5 % at rate 0.9
RATE_TOL = 5e-3


def _blocks(loop: UncertainLoop, v: Any, o: Any, lam: float, k: Any = 0.0, eps: Any = None) -> Any:
    """The dual LMI's symmetric matrix; ``k`` multiplies ``E E'`` (``eps r^2``, or ``s``). Without
    ``eps`` (no uncertainty) the S-procedure's row and column go: their ``-eps I`` would carry ``H W``
    alone."""
    A, Bw, C, D0, F, G = loop.A, loop.Bw, loop.C, loop.D0, loop.F, loop.G
    AW = o.mm(o.c(A), v.Wx)
    BR1, BR2 = o.mm(o.c(Bw), v.R1), o.mm(o.c(Bw), v.R2)
    CD0 = C @ D0
    rows = [[-v.Wx, None, None, AW.T, None, -o.mm(o.c(C), AW).T, o.mm(o.c(F), v.Wx).T],
            [-v.We, None, BR1.T, None, -o.mm(o.c(C), BR1).T, o.mm(o.c(G), v.R1).T],
            [-(lam ** 2) * v.Wp, BR2.T, v.Wp, v.Wp - o.mm(o.c(C), BR2).T, o.mm(o.c(G), v.R2).T],
            [-v.Wx + k * o.c(D0 @ D0.T), None, -k * o.c(D0 @ CD0.T), None],
            [-v.We, None, None],
            [-v.Wp + k * o.c(CD0 @ CD0.T), None],
            [None if eps is None else -eps * o.eye(D0.shape[1])]]
    if eps is None:
        rows = [row[:-1] for row in rows[:-1]]
    return o.sym(rows, name="along the trial, rate lam")


def _declare(prog: LMIProgram, loop: UncertainLoop) -> None:
    N, p = loop.A.shape[0], loop.C.shape[0]
    prog.symmetric("Wx", N)
    prog.symmetric("We", p)
    prog.symmetric("Wp", p)
    prog.matrix("R1", p, p)
    prog.matrix("R2", p, p)


def _W(v: Any, o: Any) -> Any:
    N, p = v.Wx.shape[0], v.We.shape[0]
    Z = o.zeros
    return o.block([[v.Wx, Z(N, p), Z(N, p)], [Z(p, N), v.We, Z(p, p)], [Z(p, N), Z(p, p), v.Wp]])


def rate_design_lmi(loop: UncertainLoop, radius: float, lam: float) -> LMIProgram:
    """Feasibility: learning gains for which the loop's repetitive process contracts by ``lam`` from
    trial to trial for every ``||Delta|| <= radius`` (``lam = 1``: stability along the trial)."""
    prog = LMIProgram(f"learning gains at rate {lam:.6g}, radius {radius:g}")
    _declare(prog, loop)
    robust = radius > 0
    if robust:
        prog.scalar("eps")
    r2 = float(radius) ** 2

    def lmi(v, o):
        return _blocks(loop, v, o, lam, v.eps * r2, v.eps) if robust else _blocks(loop, v, o, lam)

    prog.lmi("along the trial at the rate", lmi)
    prog.positive("W > 0", _W)
    if robust:
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound("W <= I", _W, 1.0)     # homogeneous: normalise
    return prog


def nominal_rate_design_lmi(loop: UncertainLoop, radius: float, lam: float) -> LMIProgram:
    """Feasibility: learning gains for which the model (``Delta = 0``) contracts by ``lam`` from trial
    to trial and the loop is stable along the trial for every ``||Delta|| <= radius``, one ``W`` for both."""
    prog = LMIProgram(f"learning gains at nominal rate {lam:.6g}, stable along the trial at radius {radius:g}")
    _declare(prog, loop)
    prog.lmi("along the trial at the rate, Delta = 0", lambda v, o: _blocks(loop, v, o, lam))
    if radius > 0:
        prog.scalar("eps")
        r2 = float(radius) ** 2
        prog.lmi("along the trial, every ||Delta|| <= r", lambda v, o: _blocks(loop, v, o, 1.0, v.eps * r2, v.eps))
        prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.positive("W > 0", _W)
    prog.bound("W <= I", _W, 1.0)     # homogeneous: normalise
    return prog


def radius_design_lmi(loop: UncertainLoop) -> LMIProgram:
    """``maximise s = r^2`` over learning gains: the largest radius of stability along the trial any
    gains reach on this loop (the LMI at ``lam = 1`` with ``eps = 1``; closed, a value)."""
    prog = LMIProgram("largest radius of stability along the trial over the learning gains")
    _declare(prog, loop)
    prog.scalar("s")
    prog.lmi("along the trial (s = r^2)", lambda v, o: _blocks(loop, v, o, 1.0, v.s, 1.0))
    prog.positive("W >= 0", _W)
    prog.positive("s >= 0", lambda v, o: v.s * o.eye(1))
    prog.bound(f"s <= {S_CAP:g}", lambda v, o: v.s * o.eye(1), S_CAP)
    prog.bound(f"W <= {RADIUS_BOUND:g} I", _W, RADIUS_BOUND)
    return prog


def _gains(sol: LMISolution) -> tuple[np.ndarray, np.ndarray]:
    val = sol.values
    return val["R1"] @ np.linalg.inv(val["We"]), val["R2"] @ np.linalg.inv(val["Wp"])


def fastest_gains(loop: UncertainLoop, radius: float, tol: float, solver: str = "cvxopt", *,
                  nominal: bool = False) -> tuple[np.ndarray, np.ndarray, float, LMISolution]:
    """The learning gains of the smallest certified rate at ``radius`` (``nominal``: of the model's rate,
    stable along the trial at ``radius``): ``(K, K4, lam, solution)``.

    Raises InfeasibleDesignError when no gains make the loop stable along the trial at the radius.
    """
    program = nominal_rate_design_lmi if nominal else rate_design_lmi

    def feasible(lam: float) -> LMISolution | None:
        try:
            return program(loop, radius, lam).solve(solver=solver)
        except NOT_CERTIFIED:
            return None
        except NumericalFailureError:
            if lam == 1.0:
                raise       # a breakdown where the design is decided is reported as one, not as infeasible
            return None     # inside the bisection: that rate is not certified, a slower one is kept

    found = rate_bisection(feasible, tol)
    if found is None:
        raise InfeasibleDesignError(f"no learning gains make this loop stable along the trial at radius {radius:g}"
                                    " (the rate LMI has no solution at rate 1)", status=Status.INFEASIBLE)
    lam, sol = found
    K, K4 = _gains(sol)
    return K, K4, float(lam), sol


def widest_radius(loop: UncertainLoop, solver: str = "cvxopt") -> Optimum | str:
    """The largest radius at which some learning gains make the loop stable along the trial (a value,
    the SDP's optimum), or "infeasible" / "failed"."""
    return radius_optimum(radius_design_lmi(loop), "max", solver)


#: the radius program's optimum is a value on the boundary: the gains are designed this far inside (the
#: first that solves; a failed one costs one solve, the rate LMI at rate 1). Near the optimum the strict
#: margin of the normalised LMI (W <= I) thins below the solver's: at tau = 4 the first to solve is 5 %
RADIUS_BACKOFFS = (1e-3, 3e-3, 1e-2, 2e-2, 3.5e-2, 5e-2, 0.1)


def objective_gains(loop: UncertainLoop, *, objective: str, radius: float, inner_radius: float | None,
                    tol: float = RATE_TOL,
                    solver: str = "cvxopt") -> tuple[np.ndarray, np.ndarray, float, float, LMISolution]:
    """Learning gains for ``objective`` ("rate" or "nominal_rate" at ``radius``, or "radius"): ``(K, K4,
    radius, rate, solution)``. For "radius", ``inner_radius`` is how far the loop within a trial is certified (None:
    not limiting); the gains are the fastest at the smaller of the two radii, just inside."""
    if objective in ("rate", "nominal_rate"):
        K, K4, lam, sol = fastest_gains(loop, radius, tol, solver, nominal=objective == "nominal_rate")
        return K, K4, radius, lam, sol
    opt = widest_radius(loop, solver)
    if not isinstance(opt, Optimum):
        raise InfeasibleDesignError(f"no learning gains make this loop stable along the trial at any radius"
                                    f" (the radius program ended {opt!r})", status=str(opt))
    last: Exception | None = None
    for back in RADIUS_BACKOFFS:
        r = float(opt) * (1 - back)
        if inner_radius is not None:
            r = min(r, inner_radius)
        try:
            K, K4, lam, sol = fastest_gains(loop, r, tol, solver)
            return K, K4, r, lam, sol
        except NOT_CERTIFIED as exc:    # the strict LMI thins next to the optimum
            last = exc
    assert last is not None
    raise last


def rate_checks(process: Any, law: Any, radius: float, lam: float, model: str,
                nominal: bool = False) -> tuple[dict[str, bool], dict[str, float]]:
    """The independent check of a rate or radius design: the certificate's own LMI (state block
    full, the inner loop included; a superset of the design's block-diagonal one) holds for the law
    at the radius and at the design's rate. The measures carry that rate and what it implies.

    ``nominal`` (a "nominal_rate" design): the certificate's LMI holds at ``lam`` for the model and at
    rate 1 over the ball; the rate over the ball is then found by the certificate's bisection
    (:func:`~ilc_control.certified_rate`), and the trials are those it guarantees."""
    if nominal:
        model_rate = rate_certificate(process, law, lam, radius=0.0, model=model)
        stable = rate_certificate(process, law, 1.0, radius=radius, model=model)
        checks = {"nominal rate certified by the certificate's LMI": model_rate.rate is not None,
                  "stable along the trial over the ball (the certificate's LMI)": stable.rate is not None}
        rate = certified_rate(process, law, radius=radius, model=model, tol=RATE_TOL) if stable.rate else stable
        extra = {"nominal_rate": lam, "nominal_rate_constant": model_rate.constant}
    else:
        rate = rate_certificate(process, law, lam, radius=radius, model=model)
        checks = {"rate certified by the certificate's LMI": rate.rate is not None}
        extra = {}
    measures = {"rate": float("nan") if rate.rate is None else rate.rate, "rate_constant": rate.constant, **extra}
    for f, name in ((0.01, "trials_to_1%"), (0.001, "trials_to_0.1%")):
        k = rate.trials_to(f)
        measures[name] = float("nan") if k is None else float(k)
    return checks, measures


def check_objective(objective: Any, disturbance: str, radius: Any) -> str:
    """``objective`` checked against the disturbance and radius it is asked with."""
    check_objective_name(objective, LEARNING, "the learning designs")
    if objective != "feasible" and disturbance == "nonrepetitive":
        raise ValueError(f"objective={objective!r}: designs for stability along the trial (disturbance 'none' or"
                         " 'repetitive'); Theorem 4's objective is its H-infinity level: use objective='feasible'")
    if objective == "radius":
        if disturbance != "repetitive":
            raise ValueError("objective='radius': the largest radius over the uncertainty needs"
                             f" disturbance='repetitive', got {disturbance!r}")
        if radius is not None:
            raise ValueError(f"objective='radius' finds the radius; got radius={radius!r} as well: drop it, or use"
                             " objective='rate' at that radius")
    return objective


def inner_radius(process: Any, law: Any, model: str, objective: str) -> float | None:
    """How far the loop within a trial is certified, for objective "radius" (None otherwise): the
    full law is certified no further, whatever the learning gains."""
    if objective != "radius":
        return None
    return certified_radius(process, law, model=model, part="inner")


def with_learning_gains(base: Any, K: np.ndarray, K4: np.ndarray, source: str) -> Any:
    """``base``'s loop within a trial (an inner law's ``L, K1, K2``, a direct law's ``Ld, Kd1``) with the
    learning change ``K e_k(t) + K4 e_k(t + 1)``."""
    if isinstance(base, DirectLaw):
        return DirectLaw(Ld=base.Ld, Kd1=base.Kd1, Kd2=K + K4, Kd3=K4, source=source)
    return IndirectLaw(base.L, base.K1, base.K2, K + K4, K4, structure=base.structure, source=source)


def objective_design(process: Any, base: Any, objective: str, r: float, model: str, solver: str, *,
                     checks: dict[str, bool] | None = None, measures: dict[str, float] | None = None) -> Any:
    """The learning-law design for ``objective`` ("rate", "nominal_rate" or "radius") on ``base``'s loop
    within a trial, checked by the certificate's own LMI: the :class:`Design` of ``design_indirect_ilc``
    and ``design_direct_ilc``. ``checks`` and ``measures`` are the caller's own (the direct law's gain
    recovery)."""
    K, K4, r, lam, sol = objective_gains(learning_loop(base, process, model), objective=objective, radius=r,
                                         inner_radius=inner_radius(process, base, model, objective), solver=solver)
    what = {"rate": "the fastest certified rate", "nominal_rate": "the fastest certified rate of the model, stable"
            " along the trial over the ball", "radius": "the largest certified radius"}[objective]
    part = "Kd2, Kd3 (Ld, Kd1 of the joint LMI)" if isinstance(base, DirectLaw) else "learning gains"
    where = " on the loop that runs" if model == "causal" else ""
    law = with_learning_gains(base, K, K4, f"designed: {part} for {what}{where}, radius {r:g}")
    more, rate = rate_checks(process, law, r, lam, model, nominal=objective == "nominal_rate")
    return ilc_design(process, law, sol, lmi=f"along the trial, {objective} objective"
                      + (", causal loop" if model == "causal" else ""), radius=r,
                      disturbance="none" if r == 0 else "repetitive",
                      checks={**(checks or {}), **more}, measures={**(measures or {}), **rate}, model=model)
