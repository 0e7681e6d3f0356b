"""The work of one point of a sweep: design, certify, simulate, and say what happened."""

from __future__ import annotations

import dataclasses
import functools
import time
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from .._progress import quiet
from ..analysis import certificates, radii
from ..design import design_direct_ilc, design_indirect_ilc, design_inner_loop
from ..exceptions import (CertificateError, DimensionError, DivergenceWarning, InaccurateSolutionWarning,
                          InfeasibleDesignError, ModelWarning, NumericalFailureError, SlowSolveWarning)
from ..sim import DirectILCLoop, ILCLoop, metrics

if TYPE_CHECKING:       # for the annotations only: grid.Sweep.run -> run -> this module (no import cycle)
    from .grid import Point, Settings

__all__ = ["evaluate", "MEASURES"]

#: what a record holds besides the point's parameters, in the order of a data frame's columns
MEASURES = ("status", "message", "gamma", "certified", "certified_gamma", "worst_rho", "destabilised",
            "certified_radius", "stabilisability_radius", "rms_first", "rms_final_mean", "rms_final_median",
            "rms_final_max", "trials_to_1pct", "trials_to_0.1pct", "converged", "diverged_fraction", "seconds")


def _finite(x: Any) -> float | None:
    # JSON has no NaN or infinity: a measure that is not a number is recorded as missing
    x = float(x)
    return x if np.isfinite(x) else None


@functools.lru_cache(maxsize=256)
def _bound(factory: Any, process_key: tuple, tol: float) -> float:
    # the full-information bound depends on the process only, not on the radius or the law: computed
    # once per process in each worker (the same number wherever it is computed)
    return radii.stabilisability_radius(factory(**dict(process_key)), tol=tol)


def _process(factory: Any, point: Point) -> Any:
    proc = factory(**point.process)
    if proc.uncertainty is None:
        raise ValueError("factory: the process has no uncertainty description; a radius cannot be swept")
    return dataclasses.replace(proc, uncertainty=dataclasses.replace(proc.uncertainty, radius=point.radius))


def _design(proc: Any, point: Point) -> Any:
    if point.law == "indirect":
        inner = design_inner_loop(proc, radius=point.radius)
        return design_indirect_ilc(proc, inner, disturbance=point.disturbance, radius=point.radius)
    return design_direct_ilc(proc, disturbance=point.disturbance, radius=point.radius)


def _simulate(proc: Any, law: Any, point: Point, settings: Settings) -> dict:
    loop = (ILCLoop if point.law == "indirect" else DirectILCLoop)(proc, law)
    res = loop.run(settings.trials, uncertainty=settings.uncertainty, disturbance=point.disturbance,
                   realisations=settings.realisations, seed=np.random.default_rng(point.seed), keep="rms",
                   threads=1)   # a sweep runs its points side by side: one thread each, not cores x cores
    with np.errstate(invalid="ignore", over="ignore"):
        mean = res.rms.mean(axis=0)
        last = res.rms[:, -1]
    level = proc.reference_level
    to1 = metrics.trials_to(mean, 1e-2 * level, sustained=True)
    to01 = metrics.trials_to(mean, 1e-3 * level, sustained=True)
    return {"rms_first": _finite(mean[0]), "rms_final_mean": _finite(mean[-1]),
            "rms_final_median": _finite(np.median(last)), "rms_final_max": _finite(np.max(last)),
            "trials_to_1pct": to1, "trials_to_0.1pct": to01, "converged": to1 is not None,
            "diverged_fraction": float(np.mean(res.diverged))}


def evaluate(factory: Any, point: Point, settings: Settings) -> dict:
    """Everything a sweep records about one point; never raises (an error is recorded with its message)."""
    t0 = time.perf_counter()
    rec: dict = {**point.identity, **dict.fromkeys(MEASURES)}
    rec.update(point.identity)          # the measures' names never hide the point's own
    try:
        proc = _process(factory, point)
        # a sweep shows its own bar (of points), and what these warn of is recorded instead: the status,
        # the divergence, the certificate, the seconds
        with warnings.catch_warnings(), quiet():
            for w in (InaccurateSolutionWarning, DivergenceWarning, ModelWarning, SlowSolveWarning):
                warnings.simplefilter("ignore", w)
            rec["stabilisability_radius"] = _bound(factory, tuple(sorted(point.process.items())),
                                                   settings.tolerance)
            try:
                design = _design(proc, point)
            except InfeasibleDesignError as exc:
                rec.update(status="infeasible", message=str(exc))
                return rec
            except CertificateError as exc:       # an answer that failed its check: neither "no solution" nor a design
                rec.update(status="certificate failed", message=str(exc))
                return rec
            except NumericalFailureError as exc:     # not infeasible: nothing is known
                rec.update(status="numerical failure", message=str(exc))
                return rec
            except (ValueError, TypeError, DimensionError) as exc:
                rec.update(status="refused", message=f"{type(exc).__name__}: {exc}")
                return rec
            rec.update(status="designed", message="", gamma=_finite(design.gamma) if design.gamma is not None else None)
            cert = certificates.certify(proc, design, radius=point.radius)
            rec.update(certified=bool(cert.certified), certified_gamma=None if cert.gamma is None else _finite(cert.gamma),
                       worst_rho=None if cert.worst_rho is None else _finite(cert.worst_rho),
                       destabilised=cert.destabilising is not None)
            if settings.certified_radius:
                rec["certified_radius"] = _finite(radii.certified_radius(proc, design, tol=settings.tolerance))
            rec.update(_simulate(proc, design, point, settings))
    except Exception as exc:        # a point that raises is recorded, never drops the sweep
        rec.update(status="error", message=f"{type(exc).__name__}: {exc}")
    finally:
        rec["seconds"] = round(time.perf_counter() - t0, 3)
    return rec
