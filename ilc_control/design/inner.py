"""Theorem 1: the robust H-infinity inner loop (observer gain L, feedback K1, K2).

The LMI solved by default is (14) corrected as ERRATA A1 says: block (2, 4) is
``W C~^T``. As printed (``C~^T``) the problem is invariant under
``(W, P, R, eps, rho) -> (tW, tP, tR, t eps, rho / t)``, so its infimum is 0 and never
attained; ``formulation="as_printed"`` builds it anyway, for teaching, and its
rho_c then falls with the bound put on W.

Gains are recovered exactly through the structure of ERRATA A2:
``W = diag(W11, W22)``, ``C W22 = N C``, ``P = [P1, -M C]``, ``R = [[0, Z C], [0, -Z C]]``,
so ``L = Z N^-1``, ``K1 = M N^-1``, ``K2 = P1 W11^-1 + K1 C``.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

import numpy as np

from .._progress import long_running
from .objectives import INNER, check_objective_name
from .._validation import as_int, as_positive_float, choice
from ..exceptions import DesignError, InfeasibleDesignError, Status
from ..analysis import hinf_norm
from ..laws import MODELS, InnerLaw
from ..lmi import NumericOps
from ..model import BatchProcess, kappa_grid
from .common import W_BOUND, at_nominal_delay, check_process, radius_of, recorded, require_checks, unstable_delays
from .result import Design
from .basis import canonical_basis, law_from_basis
from ..analysis.radii import radius_optimum
from .inner_radius import largest_radius, theorem1_radius_lmi
from .theorem1 import FORMULATIONS, inner_loop_lmi

__all__ = ["design_inner_loop", "inner_loop_lmi"]

STRUCTURE_CHOICES = ("auto", "predictor", "augmented")


@recorded
@long_running("design_inner_loop")
def design_inner_loop(process: BatchProcess, *, robust: bool = True, radius: float | None = None,
                      model: str = "causal", structure: str = "auto", objective: str = "gamma",
                      formulation: str = "corrected", w_bound: float = W_BOUND, solver: str = "cvxopt",
                      kappa_grid: int = 21) -> Design:
    """Theorem 1: minimise rho_c = gamma_c^2 over the robust H-infinity LMI (14).

    Parameters
    ----------
    process : BatchProcess
        With a ``tau_range`` wider than one delay (``model="causal"``, ``objective="gamma"``), Theorem 1
        is solved at the nominal delay and kept if it is certified at every delay of the range; else its
        gains are re-tuned for the worst spectral radius over the range (the predictor stays the
        nominal delay's) and certified by the robust-stability LMIs at every delay, each with its own
        Lyapunov matrix, or one common to all for ``delay_varies="sample"``
        (module ``ilc_control.design.inner_range``; ``gamma`` is then None: no level is designed). Not
        covered: :class:`InfeasibleDesignError` naming the delays.
    robust : bool
        False: the nominal form (Delta = 0), the loop the paper designs with (22)
        for Case 1; (22) is (14) without the uncertainty rows and columns.
    radius : float, optional
        Uncertainty radius; default the process's own (ERRATA A10).
    model : {"causal", "delay_free"}
        ``"causal"`` (default): a design certified for the loop that runs, in the structure
        ``structure`` says. ``"delay_free"``: the paper's design on its delay-free model (11),
        run with an observer and predictor (the reproduction's), certified for (11) only.
    structure : {"auto", "predictor", "augmented"}
        For ``model="causal"``: ``"augmented"`` is Theorem 1 on the delayed plant, its state
        ``[x; u(t-tau); ..; u(t-1)]`` (:meth:`BatchProcess.augmented`); the law observes that
        state, ``u = K1 (y_r(t + tau) - y) + K2 xh_a``, and needs no predictor. ``"predictor"`` is the
        paper's structure (observer of x, tau-step predictor) with Theorem 1 solved on the
        delay-free model at ``radius``, kept only if :func:`~ilc_control.certify` certifies the
        loop that runs at that radius; ``gamma`` is then the certified level of that loop. Its
        set-point response is the delay-free loop's, which the learning laws need: on the
        augmented loop Theorem 3 has no solution at tau = 10 already at radius 0.1, on the
        predictor loop it has at 0.2. ``"auto"`` (default): the predictor structure where it is
        certified at ``radius``, else the augmented one (which reaches larger radii: 0.43 against
        0.29 at tau = 10); ``objective="radius"`` always takes the augmented one.
    objective : {"gamma", "radius"}
        ``"radius"``: the largest radius (to 1 %) for which this structure is feasible, then
        minimise gamma_c there; ``radius`` is then ignored.
    formulation : {"corrected", "as_printed"}
        ``"as_printed"`` reproduces the paper's (14) and its artifact (ERRATA A1).
    w_bound : float
        ``W <= w_bound I``, which makes boundary optima attainable (ERRATA A9).
    kappa_grid : int
        Points of the frozen-kappa grid the independent checks use.

    Returns
    -------
    Design
        ``law`` is an :class:`ilc_control.InnerLaw`; ``gamma`` is gamma_c; ``closed_loop``
        the nominal loop (12) ``d -> e_r``; ``measures`` holds its true H-infinity norm
        (``hinf_norm``, never above ``gamma``), the largest spectral radius of ``A_hat`` over
        the frozen-kappa grid (``spectral_radius``), the largest frozen-kappa H-infinity norm
        (``frozen_hinf_max``, which the LMI bounds by ``gamma`` too) and the relative error
        of the gain recovery (15) (``recovery_error``, zero to round-off).

    Raises
    ------
    InfeasibleDesignError, CertificateError, SolverNotAvailableError

    Examples
    --------
    >>> import ilc_control as ilc
    >>> inner = ilc.design_inner_loop(ilc.cases.injection_molding(), model="delay_free")
    >>> inner.gamma >= 1 and inner.hinf_norm <= inner.gamma and inner.certificate.holds
    True
    >>> causal = ilc.design_inner_loop(ilc.cases.injection_molding(tau=4), radius=0.2, structure="augmented")
    >>> causal.law.structure, causal.law.L.shape     # an observer of [x; u(t-4) .. u(t-1)]
    ('augmented', (6, 1))
    """
    check_process(process)
    choice("model", model, MODELS)
    check_objective_name(objective, INNER, "design_inner_loop")
    choice("formulation", formulation, FORMULATIONS)
    w_bound = as_positive_float("w_bound", w_bound)
    points = as_int("kappa_grid", kappa_grid, minimum=2)
    if not isinstance(robust, bool):
        raise TypeError(f"robust: expected True or False, got {robust!r}")
    if model == "delay_free":
        if objective == "radius":
            return _at_largest_radius(process, formulation, w_bound, solver, points)
        return _theorem1(process, radius_of(process, radius, robust), formulation, w_bound, solver, points)
    choice("structure", structure, STRUCTURE_CHOICES)
    if objective == "gamma" and len(process.delays) > 1:
        # Theorem 1 at the nominal delay, kept if it covers the range, else re-tuned over it
        nominal = design_inner_loop(at_nominal_delay(process), robust=robust, radius=radius, model=model,
                                    structure=structure, formulation=formulation, w_bound=w_bound, solver=solver,
                                    kappa_grid=kappa_grid)
        return _over_the_range(process, nominal)
    if objective == "gamma":
        _within_bound(process, radius_of(process, radius, robust))
    aug = process.augmented()
    if objective == "gamma" and structure != "augmented":
        r = radius_of(process, radius, robust)
        design = _predictor_design(process, r, formulation, w_bound, solver, points, required=structure == "predictor")
        if design is not None:
            return design
    elif structure == "predictor":
        raise ValueError("structure='predictor' with objective='radius': the largest radius is sought for the"
                         " augmented structure only; use certified_radius for a predictor design")
    r = radius_of(process, radius, robust)
    try:
        if objective == "radius":
            from ..analysis import stabilisability_radius
            d = _at_largest_radius(aug, formulation, w_bound, solver, points, stabilisability_radius(process, tol=1e-2))
            r = d.radius
        else:
            d = _theorem1(aug, r, formulation, w_bound, solver, points)
    except DesignError as exc:
        from ..analysis import stabilisability_radius
        bound = stabilisability_radius(process, tol=1e-2)
        # the hint is one SDP (and the bound, cached): an error must not cost more than the work that
        # failed (a bisection here once ran for minutes on a 5-state plant)
        reach = radius_optimum(theorem1_radius_lmi(aug), "min", solver)
        reach_text = f"at most {float(reach):.4g}" if isinstance(reach, float) else f"nothing ({reach})"
        raise type(exc)(
            f"Theorem 1 on the delayed plant (tau = {process.tau}): no certified design at radius {r:g} ({exc});"
            f" no causal controller can certify more than stabilisability_radius = {bound:.4g}, and this"
            f" structure reaches {reach_text} (objective='radius' designs there)",
            status=exc.status) from exc
    g: Any = d.law
    law = InnerLaw(g.L, g.K1, g.K2, structure="augmented",
                   source=f"designed: Theorem 1 (14) {formulation} on the delayed plant, tau {process.tau}, radius {r:g}")
    return dataclasses.replace(d, law=law, lmi=d.lmi + f", delayed plant (tau = {process.tau})")


def _over_the_range(process: BatchProcess, nominal: Design) -> Design:
    """The nominal design if it is certified over the process's delay range, else its gains re-tuned over
    the range (:func:`~ilc_control.design.inner_range.range_inner_loop`)."""
    from ..analysis import certify
    from .inner_range import range_inner_loop

    # a loop unstable at some delay of the range is not covered: the certificate (seconds at tau = 10) only
    # for a law that may be
    if (not unstable_delays(process, nominal.law)
            and certify(process, nominal.law, radius=nominal.radius, part="inner", search=False,
                        level=False).certified):
        return nominal
    return range_inner_loop(process, nominal, nominal.radius)


#: the tolerance of the full-information bound checked before a design: the bound returned lies within
#: it below the supremum, so a radius above ``bound / (1 - BOUND_TOL)`` is beyond every causal law
BOUND_TOL = 1e-2


def _within_bound(process: BatchProcess, r: float) -> None:
    """Refuse at once a radius that no causal controller can certify: the full-information bound is
    two small SDPs, a fraction of the design's own solves before they fail (measured at tau = 10:
    benchmarks/RESULTS.md)."""
    if r <= 0 or process.uncertainty is None:
        return
    from ..analysis import stabilisability_radius

    bound = stabilisability_radius(process, tol=BOUND_TOL)
    if r > bound / (1 - BOUND_TOL):
        raise InfeasibleDesignError(
            f"Theorem 1 on the delayed plant (tau = {process.tau}): no causal controller can certify radius"
            f" {r:g}: the full-information bound is stabilisability_radius = {bound:.4g} (to {BOUND_TOL:g});"
            " ask for a smaller radius, or objective='radius' for the largest this structure reaches",
            status=Status.BEYOND_BOUND)


def _predictor_design(process: BatchProcess, r: float, formulation: str, w_bound: float, solver: str,
                      points: int, required: bool) -> Design | None:
    """The paper's structure fed by Theorem 1 on the delay-free model, if the loop that runs is certified
    at ``r`` (None otherwise, or :class:`InfeasibleDesignError` when this structure was required)."""
    from ..analysis import certify

    try:
        d = _theorem1(process, r, formulation, w_bound, solver, points)
    except DesignError:
        if required:
            raise
        return None
    # even at tau = 0 the loop that runs is not (11) under uncertainty: its law reads C x_p, the
    # model's output, where (11) reads the measured y (errata B2)
    cert = certify(process, d.law, radius=r, part="inner", search=False)
    if not cert.certified or cert.gamma is None:
        if required:
            raise InfeasibleDesignError(
                f"structure='predictor': Theorem 1 on the delay-free model solves at radius {r:g}, but the"
                f" loop that runs (tau = {process.tau}) is not certified there; use structure='augmented',"
                " or certified_radius(process, design, part='inner') for the radius it reaches",
                status=Status.NOT_CERTIFIED_ON_LOOP)
        return None
    base: Any = d.law
    law: InnerLaw = dataclasses.replace(base, source=d.law.source + f", observer and {process.tau}-step predictor,"
                              " certified on the loop that runs")
    cl = law.causal_disturbance_loop(process)
    gamma = float(cert.gamma)
    measures = {**d.measures, "gamma_delay_free": float(d.gamma or 0.0),
                "hinf_norm_delay_free": d.measures["hinf_norm"], "hinf_norm": hinf_norm(cl),
                "causal_margin": float(cert.margin or 0.0)}
    checks = {**d.checks, "certified on the loop that runs": True,
              "hinf_norm <= gamma": bool(measures["hinf_norm"] <= gamma * (1 + 1e-6))}
    require_checks(checks, "Theorem 1 (predictor structure)")
    return dataclasses.replace(d, law=law, gamma=gamma, measures=measures, checks=checks, closed_loop=cl,
                               lmi=d.lmi + f"; loop that runs (tau = {process.tau}) certified: robust stability"
                               " and H-infinity level d -> y")


def _at_largest_radius(process: BatchProcess, formulation: str, w_bound: float, solver: str, points: int,
                       bound: float | None = None) -> Design:
    """Theorem 1 at the largest feasible radius, stepping back 1 %, 2 %, 4 %, 8 % until the design's own
    solve (minimise, then back off) also succeeds: near the edge the minimisation's imposed margin may
    no longer fit, and each failed minimisation costs seconds."""
    r = largest_radius(process, w_bound, solver, bound)
    for attempt in range(5):
        try:
            return _theorem1(process, r, formulation, w_bound, solver, points)
        except DesignError:
            if attempt == 4 or r == 0:
                raise
            r *= 1 - 0.01 * 2 ** attempt
    raise AssertionError("unreachable")


def _theorem1(process: BatchProcess, r: float, formulation: str, w_bound: float, solver: str,
              points: int) -> Design:
    """:func:`_solve_theorem1`, solved again in the observable canonical basis if it fails in the
    process's own (the recovery structure is basis-dependent: :mod:`ilc_control.design.basis`)."""
    try:
        return _solve_theorem1(process, r, formulation, w_bound, solver, points)
    except DesignError as exc:
        alt = canonical_basis(process) if formulation == "corrected" else None
        if alt is None:
            raise
        canon, T = alt
        # the retry's warnings are the design's only if the retry is the design: a warning about an
        # attempt that then fails tells the user nothing (lab 05 showed one above its error message)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                d = _solve_theorem1(canon, r, formulation, w_bound, solver, points)
            except DesignError:
                raise exc from None
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    law = law_from_basis(d.law, T)
    cl = law.disturbance_loop(process)          # the same loop in the process's coordinates
    measures = {**d.measures, "hinf_norm": hinf_norm(cl), "basis_condition": float(np.linalg.cond(T))}
    checks = {**d.checks, "hinf_norm <= gamma": bool(measures["hinf_norm"] <= float(d.gamma or 0) * (1 + 1e-6))}
    require_checks(checks, "Theorem 1 (observable canonical basis)")
    return dataclasses.replace(d, law=law, closed_loop=cl, measures=measures, checks=checks,
                               lmi=d.lmi + ", solved in the observable canonical basis")


def _solve_theorem1(process: BatchProcess, r: float, formulation: str, w_bound: float, solver: str,
                    points: int) -> Design:
    """Solve (14) at radius r, recover the gains (15), run the independent checks."""
    prog, st, (Wf, Pf, Rf) = inner_loop_lmi(process, radius=r, formulation=formulation, w_bound=w_bound)
    sol = prog.solve(minimise=lambda v, o: v.rho, solver=solver)
    val = sol.values
    C = process.C
    Ninv = np.linalg.inv(st.N(val, "W22_"))
    K1 = val["M"] @ Ninv
    law = InnerLaw(val["Z"] @ Ninv, K1, np.linalg.solve(val["W11"].T, val["P1"].T).T + K1 @ C,
                   source=f"designed: Theorem 1 (14) {formulation}, radius {r:g}")
    # Exactness of recovery (15): P W^-1 and R W^-1 in the required shapes.
    o = NumericOps()
    v = prog.numeric(val)
    Wn = Wf(v, o)
    Winv = np.linalg.inv(Wn)
    # round-off in P W^-1 grows with the conditioning of W (large for the delayed plant's state)
    rec_tol = max(1e-10, 1e-15 * float(np.linalg.cond(Wn)))
    Kt, Lt = law.Ktilde(C), law.Ltilde(C)
    rec = max(np.max(np.abs(Pf(v, o) @ Winv - Kt)), np.max(np.abs(Rf(v, o) @ Winv - Lt)))
    rho = float(val["rho"].reshape(-1)[0])
    gamma = float(np.sqrt(rho))
    cl = law.disturbance_loop(process)
    measures = _frozen_measures(process, law, r, points)
    measures.update(hinf_norm=hinf_norm(cl), recovery_error=float(rec / max(1.0, np.max(np.abs(Kt)),
                                                                            np.max(np.abs(Lt)))),
                    w_bound=w_bound, rho=rho)
    # recovery judged by what matters: exact to round-off, or else the LMI re-evaluated with the
    # recovered gains (P = K~ W, R = L~ W rebuilt from them) still holds: they are certified
    exact = measures["recovery_error"] < rec_tol
    if not exact:
        N = st.N(val, "W22_")
        rebuilt = {**val, "P1": (law.K2 - K1 @ C) @ val["W11"], "M": K1 @ N, "Z": law.L @ N}
        exact = prog.certify(rebuilt, sol.certificate.margin).holds
    checks = {
        "hinf_norm <= gamma": bool(measures["hinf_norm"] <= gamma * (1 + 1e-6)),
        "stable over the uncertainty set": bool(measures["spectral_radius"] < 1),
        "recovery exact": bool(exact),
    }
    if formulation == "corrected":
        checks["frozen-kappa H-infinity <= gamma"] = bool(measures["frozen_hinf_max"] <= gamma * (1 + 1e-6))
        require_checks(checks, "Theorem 1")
    elif not checks["hinf_norm <= gamma"]:
        warnings.warn(
            f"(14) as printed: its gamma_c = {gamma:.4g} is not an H-infinity bound (the true norm is"
            f" {measures['hinf_norm']:.4g}); rho_c only reflects the bound W <= {w_bound:g} I (ERRATA A1)",
            UserWarning, stacklevel=3)
    return Design(law=law, lmi=f"Theorem 1 (14) {formulation}" + (", Delta = 0" if r == 0 else ""),
                  radius=r, gamma=gamma, certificate=sol.certificate, checks=checks, solution=sol,
                  closed_loop=cl, measures=measures, formulation=formulation)


def _frozen_measures(process: BatchProcess, law: InnerLaw, radius: float, points: int) -> dict[str, float]:
    """Largest spectral radius and H-infinity norm of the inner loop (12) over frozen Delta = kappa I."""
    radii, frozen = [], []
    for k in kappa_grid(radius, points):
        sys_k = law.disturbance_loop(process, k)
        radii.append(np.max(np.abs(np.linalg.eigvals(sys_k.A))))
        frozen.append(hinf_norm(sys_k))
    return {"spectral_radius": float(max(radii)), "frozen_hinf_max": float(max(frozen))}
