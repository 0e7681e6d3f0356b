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

from .._progress import long_running
from .._validation import as_positive_float, choice
from ..laws import MODELS, IndirectLaw, InnerLaw, as_law
from ..exceptions import DesignError
from ..laws.causal import learning_loop
from ..model import DISTURBANCE_KINDS, BatchProcess
from .common import W_BOUND, check_process, ilc_design, ilc_radius, recorded
from .learning import THEOREM, learning_gains
from .optimal_gains import check_objective, objective_design
from .result import Design

__all__ = ["design_indirect_ilc"]

@recorded
@long_running("design_indirect_ilc")
def design_indirect_ilc(process: BatchProcess, inner: Any, *, disturbance: str = "none",
                        radius: float | None = None, model: str = "causal", w_bound: float = W_BOUND,
                        solver: str = "cvxopt", objective: str = "feasible") -> Design:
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
    objective : {"feasible", "rate", "nominal_rate", "radius"}
        ``"feasible"`` (default): Theorem 2, 3 or 4 as the paper poses them, a feasibility problem
        whose solver returns a cautious interior point (the reproduction's). ``"rate"``: the gains
        of the fastest trial-to-trial contraction certified over the whole uncertainty ball
        (:mod:`ilc_control.design.optimal_gains`; ``disturbance`` "none" or "repetitive").
        ``"nominal_rate"``: the fastest contraction certified for the model (``Delta = 0``) among
        gains certified stable along the trial over the whole ball; it learns faster on most plants
        of the ball (injection molding, tau = 4, radius 0.5, the direct law: 8 trials to 1 % of the
        reference level against 9 for ``"rate"``), and guarantees less for the worst one
        (``measures["nominal_rate"]`` carries the model's rate). ``"radius"``: the
        gains certified for the largest radius, which the result's ``radius`` then holds
        (``disturbance="repetitive"``, no ``radius``). All carry ``measures["rate"]``, the rate
        :func:`~ilc_control.certified_rate` certifies over the ball, and the trials it implies to 1 %
        and 0.1 % of the first trial's error (``measures["trials_to_1%"]``, an upper bound).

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
    objective = check_objective(objective, disturbance, radius)
    if radius is None and disturbance != "none" and getattr(inner, "law", None) is not None:
        radius = getattr(inner, "radius", None) or None    # the inner design's own radius
    r = ilc_radius(process, disturbance, radius, "Theorem 2 is nominal; for uncertainty use"
                   " disturbance='repetitive' (Theorem 3) or 'nonrepetitive' (Theorem 4)")
    if objective != "feasible":
        return objective_design(process, inner_law, objective, r, model, solver)
    try:
        K, K4, sol = learning_gains(learning_loop(inner_law, process, model), disturbance=disturbance,
                                    radius=r, w_bound=w_bound, solver=solver)
    except DesignError as exc:
        if model != "causal" or process.tau == 0:
            raise
        hint = (" The inner loop has the augmented structure, whose set-point response resonates; the"
                " predictor structure (design_inner_loop(..., structure='predictor')) suits the learning laws"
                if inner_law.augmented else "")
        raise type(exc)(
            f"{THEOREM[disturbance]} on the loop that runs (tau = {process.tau}) has no solution at radius"
            f" {r:g} for this inner loop ({exc}).{hint} A smaller radius may solve; certified_radius(process,"
            " inner, part='inner') says how far the inner loop itself is certified.", status=exc.status) from exc
    law = IndirectLaw(inner_law.L, inner_law.K1, inner_law.K2, K + K4, K4, structure=inner_law.structure,
                      source=f"designed: Theorem 1 + {THEOREM[disturbance]}"
                             f"{' on the loop that runs' if model == 'causal' else ''}, radius {r:g}")
    return ilc_design(process, law, sol, lmi=THEOREM[disturbance] + (", causal loop" if model == "causal" else ""),
                      radius=r, disturbance=disturbance, level="gamma", model=model)

