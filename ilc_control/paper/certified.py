"""The table "certified for the loop that runs": every law of the reproduction, judged on the paper's
delay-free model and on the causal loop with the true delay, beside the full-information bound."""

from __future__ import annotations

import time

import warnings
from functools import partial
from typing import Any, Callable

from ..analysis import certified_radius, certify, destabilising_radius, stabilisability_radius
from ..design.common import W_BOUND
from ..design.inner_radius import largest_radius
from ..exceptions import InaccurateSolutionWarning
from . import cases

__all__ = ["bound_tasks", "certified_tasks", "radius_map_tasks", "run_tasks", "timed", "longest_first", "TAUS",
           "MAP_TAUS"]

TAUS = (4, 10)
#: the delays of the radius map: (every curve, the augmented design's too) in quick and full mode;
#: the augmented design's largest radius costs 4.9-6.6 s at tau = 10 and 26 s at 12 (one SDP, then
#: Theorem 1's own LMI stepped down from its optimum), so it stops at 12
MAP_TAUS = {True: ((0, 4, 10), (0, 4, 10)), False: (tuple(range(0, 21, 2)), tuple(range(0, 13, 2)))}


def _laws(objects: dict, quick: bool) -> list[tuple[str, str, Any]]:
    keys = [(3, "indirect"), (3, "direct")] if quick else [(c, law) for c in (1, 2, 3) for law in ("indirect", "direct")]
    rows = []
    for case, law in keys:
        rows.append((f"case{case}/{law}", "paper", cases.paper_gains(case, law)))
        rows.append((f"case{case}/{law}", "designed", objects[(case, law)].law))
    return rows


def _judge(tau: int, law: Any, tol: float) -> tuple:
    # tasks carry the delay and the plain law, not the process nor the design: a control.StateSpace
    # does not pickle, and a pool runs these
    p = cases.injection_molding(tau=tau)
    return (certified_radius(p, law, tol=tol), destabilising_radius(p, law, tol=tol),
            certify(p, law, radius=p.radius))


def _free_radius(law: Any, tol: float) -> float:
    return certified_radius(cases.injection_molding(tau=4), law, model="delay_free", tol=tol)


def _bound(tau: int, tol: float) -> float:
    return stabilisability_radius(cases.injection_molding(tau=tau), tol=tol)


def _quiet(fn: Callable[[], Any]) -> Any:
    # in this process or a pool's: the radii's inaccurate minimisations are expected
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        return fn()


Task = tuple  # (step name, a picklable zero-argument callable)

# Measured seconds of the longest tasks (one process, 2026-12-14): the radius map's point at tau = 10
# (the augmented design's largest radius) 13.5, a law's certificates at tau = 10 2-5, at tau = 4
# about 1, the rest below. A pool that starts the longest first ends soonest.


def _weight(name: str) -> float:
    tau = int(name.rsplit("tau = ", 1)[1]) if "tau = " in name else 4
    return tau ** 2 * (3 if name.startswith("radius map") else 1)


def longest_first(tasks: list[Task]) -> list[Task]:
    """The tasks in the order a pool should start them: the slowest expected first (by delay)."""
    return sorted(tasks, key=lambda task: -_weight(task[0]))


def _tolerance(quick: bool) -> float:
    return 5e-2 if quick else 1e-2


def bound_tasks(*, quick: bool) -> list[Task]:
    """The table's steps that need no design: the full-information bound at each delay."""
    return [(f"stabilisability radius, tau = {tau}", partial(_bound, tau, _tolerance(quick))) for tau in TAUS]


def certified_tasks(objects: dict, *, quick: bool) -> tuple[list[Task], Callable[[dict], dict]]:
    """The certified-radius table's steps (independent: a pool may run them), and the function that
    assembles their values, by step name, into the table.

    Certified radii of every law (the paper's gains and the corrected designs) at tau = 4 and 10.
    ``objects`` are the reproduction's designs by ``(case, law)``. Each row: the certified radius
    on the delay-free model (11)/(61), on the causal loop, the smallest destabilising radius the
    search found, and the full-information bound; and whether the law is certified at the
    case study's radius 0.5. Quick mode covers Case 3 only, with a coarser tolerance.
    """
    tol = _tolerance(quick)
    tasks: list[Task] = bound_tasks(quick=quick)
    laws = _laws(objects, quick)
    for name, gains, law in laws:
        tasks.append((f"certified radius, {name} {gains}, delay-free", partial(_quiet, partial(_free_radius, law, tol))))
        tasks += [(f"certified radius, {name} {gains}, tau = {tau}", partial(_quiet, partial(_judge, tau, law, tol)))
                  for tau in TAUS]

    def assemble(value: dict) -> dict:
        rows = []
        for name, gains, _ in laws:
            free = value[f"certified radius, {name} {gains}, delay-free"]
            for tau in TAUS:
                causal, bad, cert = value[f"certified radius, {name} {gains}, tau = {tau}"]
                rows.append({"law": name, "gains": gains, "tau": tau, "delay_free_radius": free,
                             "causal_radius": causal, "destabilising_radius": bad,
                             "stabilisability_radius": value[f"stabilisability radius, tau = {tau}"],
                             "certified_at_0.5": cert.certified, "worst_rho_at_0.5": cert.worst_rho})
        return {"tolerance": tol, "radius": cases.injection_molding(tau=4).radius, "rows": rows}

    return tasks, assemble


def timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    """``fn()`` and the seconds it worked: what a pool's task sends back, so that the reproduction's
    timings say the work of a pooled task, not the moment its result was waited for."""
    t = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t


def run_tasks(tasks: list[Task], step: Callable[[str, Callable[[], Any]], Any], submitted: dict,
              worked: dict[str, float] | None = None) -> dict:
    """Each task's value by name, through ``step``; ``submitted`` holds futures (of :func:`timed`) of the
    tasks already running in a pool: their step waits for the result, and ``worked`` gets the seconds
    the worker spent on it."""
    def pooled(name: str) -> Callable[[], Any]:
        def wait() -> Any:
            value, seconds = submitted[name].result()
            if worked is not None:
                worked[name] = seconds
            return value
        return wait

    return {name: step(name, pooled(name) if name in submitted else fn) for name, fn in tasks}


def _map_point(tau: int, inner: Any, augmented: bool, tol: float) -> dict[str, Any]:
    p = cases.injection_molding(tau=tau)
    bound = stabilisability_radius(p, tol=tol)
    row = {"tau": tau, "stabilisability_radius": bound,
           "predictor_radius": certified_radius(p, inner, part="inner", tol=tol), "augmented_radius": None}
    if augmented:
        row["augmented_radius"] = largest_radius(p.augmented(), W_BOUND, "cvxopt", bound)
    return row


def radius_map_tasks(objects: dict, *, quick: bool) -> tuple[list[Task], Callable[[dict], dict]]:
    """The radius map's steps and the function that assembles their values.

    The radius certified for the loop that runs against the delay, beside the full-information bound.
    Per tau: ``stabilisability_radius``; ``predictor_radius``, the inner loop of the paper's structure
    (observer + predictor) fed by the corrected Theorem 1 design (radius 0.5, the delay-free model),
    certified on the loop that runs; ``augmented_radius``, the largest radius at which Theorem 1 on the
    delayed plant is feasible (None beyond the delays it is computed for).
    """
    taus, aug_taus = MAP_TAUS[bool(quick)]
    tol = 2e-2
    inner = objects[(3, "indirect")].law.inner
    tasks = [(f"radius map, tau = {tau}", partial(_quiet, partial(_map_point, tau, inner, tau in aug_taus, tol)))
             for tau in taus]
    return tasks, lambda value: {"tolerance": tol, "rows": [value[name] for name, _ in tasks]}
