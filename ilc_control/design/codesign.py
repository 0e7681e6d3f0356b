"""The inner loop chosen for the learning: a search over Theorem 1's designs for the fastest certified law.

Theorem 1 designs the inner loop for ``d -> y`` alone; the learning law then inherits whatever
loop it gets. Designed at a larger radius than the one the law must be certified for, the inner
loop is more cautious within a trial (its H-infinity level grows) and the learning gains certified
for it may contract faster from trial to trial. Measured on the injection-molding case (predictor
structure, 50 realisations of repeated uncertainty, no disturbance): at tau = 4, radius 0.5, the certified rate falls
from 0.918 (inner loop designed at 0.5) to 0.879 (at 0.54-0.72) and the trials to 1 % of the
reference level from 12 to 10; at tau = 10, radius 0.2, from 0.895 to 0.859 (at 0.23-0.25) and 14 to 12.

With the learning gains fixed, the along-the-trial certificate is bilinear in the inner gains and its
Lyapunov matrix, so Theorem 1 cannot simply be posed again with the learning in it. Here the inner loop
is searched over Theorem 1's own family (its design radius), every candidate a certified design and
its learning gains certified by the objective's LMI; the best is kept, so the objective never gets
worse than the plain chain's (the first candidate). :func:`~ilc_control.joint_design` goes on from any
law by alternating convex steps (the Lyapunov matrices with the gains fixed, then the gains with them
fixed, where the certificate is linear in the gains), for the radius or the rate.
Each candidate is one row of :attr:`CoDesign.history`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._progress import long_running
from .objectives import CODESIGN, check_objective_name
from .._validation import as_positive_float, choice, refuse_complex
from ..exceptions import NOT_CERTIFIED, InfeasibleDesignError, Status
from ..model import BatchProcess
from .common import W_BOUND, at_nominal_delay, check_process, covers_the_range
from .indirect import design_indirect_ilc
from .inner import design_inner_loop
from .result import Design

__all__ = ["CoDesign", "codesign_indirect", "INNER_STEPS"]

#: the inner loop's design radius over the law's radius, tried in this order until Theorem 1 (on the
#: loop that runs) has no solution: 1.35 and 1.5 reach the predictor structure's limit on the case
#: study (0.72 at tau = 4 for 0.5, 0.28 at tau = 10 for 0.2)
INNER_STEPS = (1.0, 1.1, 1.2, 1.35, 1.5)


@dataclass(frozen=True)
class CoDesign:
    """The best inner loop and learning gains found, and every candidate tried.

    ``history[i]``: ``inner_radius``, ``rate`` (``objective="rate"``), ``nominal_rate``
    (``"nominal_rate"``) or ``radius`` (the certified radius,
    ``"radius"``), ``gamma`` (the inner loop's level), ``trials_to_1%``, ``improved`` (whether it
    beat every candidate before it) and ``reason`` (None, or why the candidate has no design).
    """

    inner: Design
    design: Design
    objective: str
    history: tuple

    @property
    def law(self) -> Any:
        """The law found (``design.law``)."""
        return self.design.law

    @property
    def iterations(self) -> int:
        """Candidates tried."""
        return len(self.history)

    def __repr__(self) -> str:
        best = next(h for h in self.history if h["inner_radius"] == self.inner.radius)
        key = _key(self.objective)
        return (f"CoDesign({self.objective}: {key} {best[key]:.4g} with the inner loop designed at radius"
                f" {self.inner.radius:.4g}; {self.iterations} candidates, the first {self.history[0][key]:.4g})")


def _key(objective: str) -> str:
    """The history's column for the objective: the objective's own name, as in a joint design's history."""
    return objective


@long_running("codesign_indirect")
def codesign_indirect(process: BatchProcess, *, radius: float | None = None, objective: str = "rate",
                      disturbance: str = "repetitive", inner_radii: Any = None, w_bound: float = W_BOUND,
                      solver: str = "cvxopt") -> CoDesign:
    """The inner loop (Theorem 1, the loop that runs, predictor structure) and the learning gains of the
    indirect law chosen together for the fastest certified rate (or the widest certified radius).

    Parameters
    ----------
    process : BatchProcess
    radius : float, optional
        The radius the law is certified for (the rates' objectives; default the process's own).
    objective : {"rate", "nominal_rate", "radius"}
        As in :func:`~ilc_control.design_indirect_ilc`.
    disturbance : {"none", "repetitive"}
    inner_radii : sequence of float, optional
        The inner loop's design radii to try, each at least ``radius`` for the rates' objectives
        (default the process's radius times :data:`INNER_STEPS`, stopping at the first without a
        design).

    Returns
    -------
    CoDesign

    Examples
    --------
    >>> import ilc_control as ilc
    >>> cd = ilc.codesign_indirect(ilc.cases.injection_molding(tau=4), radius=0.5, inner_radii=[0.5, 0.55])
    >>> h = cd.history
    >>> h[1]["rate"] < h[0]["rate"] and cd.design.measures["rate"] == h[1]["rate"]
    True
    """
    check_process(process)
    # posed at the nominal delay; a range is certified at the end (refused, naming the delays not covered)
    wide, process = process, at_nominal_delay(process)
    check_objective_name(objective, CODESIGN, "codesign_indirect")
    choice("disturbance", disturbance, ("none", "repetitive"))
    if objective == "radius" and disturbance != "repetitive":
        raise ValueError('objective="radius": expected disturbance="repetitive" (the objective designs pose'
                         f' Theorem 3), got {disturbance!r}')
    r = process.radius if radius is None else as_positive_float("radius", radius, allow_zero=True)
    if objective == "radius" and radius is not None:
        raise ValueError('radius: objective="radius" finds the radius itself; expected no radius, got'
                         f" {radius!r}")
    if inner_radii is None:
        candidates = [r * s for s in INNER_STEPS]
        stop_at_first_failure = True
    else:
        refuse_complex("inner_radii", inner_radii)
        candidates = [float(x) for x in np.atleast_1d(np.asarray(inner_radii, dtype=float))]
        # the rate is certified at r, so its inner loop must be too; the radius objective has no r of its own
        least = r if objective != "radius" else 0.0
        if not candidates or not all(np.isfinite(candidates)) or min(candidates) < least:
            what = f"{least:g} (the law's radius)" if objective != "radius" else f"{least:g}"
            raise ValueError(f"inner_radii: expected finite radii of at least {what}, got {inner_radii!r}")
        stop_at_first_failure = False
    key = _key(objective)
    better = (lambda a, b: a < b) if objective != "radius" else (lambda a, b: a > b)
    history: list[dict] = []
    best: tuple | None = None
    for rho in candidates:
        row: dict = {"inner_radius": rho, key: np.nan, "gamma": np.nan, "trials_to_1%": np.nan,
                     "improved": False, "reason": None}
        try:
            inner = design_inner_loop(process, radius=rho, structure="predictor", w_bound=w_bound, solver=solver)
            law = design_indirect_ilc(process, inner, disturbance=disturbance, w_bound=w_bound, solver=solver,
                                      objective=objective, **({} if objective == "radius" else {"radius": r}))
        except NOT_CERTIFIED as exc:
            row["reason"] = str(exc)
            history.append(row)
            if stop_at_first_failure:
                break
            continue
        value = law.measures[key] if objective != "radius" else law.radius
        row.update({key: float(value), "gamma": float(inner.gamma),
                    "trials_to_1%": float(law.measures["trials_to_1%"])})
        if best is None or better(value, best[0]):
            row["improved"] = True
            best = (value, inner, law)
        history.append(row)
    if best is None:
        raise InfeasibleDesignError(
            f"no inner loop among those tried (design radii {', '.join(f'{c:.4g}' for c in candidates)}) has"
            f" certified learning gains: {history[0]['reason']}", status=Status.INFEASIBLE)
    covers_the_range("codesign_indirect", wide, best[2].law, best[2].radius)
    return CoDesign(inner=best[1], design=best[2], objective=objective, history=tuple(history))
