"""What the designs share: argument checks, the radius a design uses, the W bound, and the
wrapper that times a design and records its warnings."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import time
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .._validation import as_positive_float
from ..analysis import stability_along_trial
from ..exceptions import CertificateError, InfeasibleDesignError, Status
from ..lmi import LMISolution
from ..model import BatchProcess
from .result import Design

__all__ = ["W_BOUND", "check_process", "radius_of", "ilc_radius", "require_checks", "recorded", "ilc_design"]

#: Upper bound on the Lyapunov-type variables (ERRATA A9); reported when active.
W_BOUND = 1e4


def check_process(process: Any) -> BatchProcess:
    if not isinstance(process, BatchProcess):
        raise TypeError(f"process: expected a BatchProcess, got {type(process).__name__}")
    return process


def radius_of(process: BatchProcess, radius: float | None, robust: bool = True) -> float:
    """The uncertainty radius a design uses: the process's own unless given (ERRATA A10)."""
    if not robust:
        if radius not in (None, 0, 0.0):
            raise ValueError(f"radius: robust=False designs the nominal loop (Delta = 0); got radius={radius!r}"
                             " as well: drop it, or use robust=True")
        return 0.0
    if radius is None:
        return process.radius
    r = as_positive_float("radius", radius, allow_zero=True)
    if r > 0 and process.uncertainty is None:
        raise ValueError("radius: this process has no uncertainty description (D, Fa, Fb)")
    return r


def ilc_radius(process: BatchProcess, disturbance: str, radius: float | None, nominal_hint: str) -> float:
    """Radius of an ILC design: 0 for the nominal LMI (disturbance "none"), else the process's own."""
    if disturbance == "none":
        if radius not in (None, 0, 0.0):
            raise ValueError(f"radius: {nominal_hint}")
        return 0.0
    return radius_of(process, radius)


def require_checks(checks: dict[str, bool], name: str) -> None:
    """A certified design whose independent checks fail is not a design."""
    if not all(checks.values()):
        failed = ", ".join(k for k, ok in checks.items() if not ok)
        raise CertificateError(f"{name}: the certified design fails its independent checks: {failed}",
                               status=Status.CHECK_FAILED)


def _module_of(filename: str) -> str:
    parts = Path(filename).with_suffix("").parts
    return ".".join(parts[parts.index("ilc_control"):]) if "ilc_control" in parts else Path(filename).stem


def at_nominal_delay(process: Any) -> Any:
    """The process with its nominal delay alone: the designs' LMIs are posed there (a range is judged by
    :func:`covers_the_range` afterwards)."""
    if not isinstance(process, BatchProcess) or len(process.delays) < 2:
        return process
    return dataclasses.replace(process, tau_range=None, delay_varies="constant")


def unstable_delays(process: Any, law: Any) -> list[int]:
    """The delays of ``process.delays`` where the law's loop within the trial (nominal plant) has a spectral
    radius of at least 1: no certificate can hold there."""
    from ..laws.causal import natural_loop

    ctrl = law.controller(process)
    return [d for d in process.delays if np.max(np.abs(np.linalg.eigvals(natural_loop(process, ctrl, delay=d).A))) >= 1]


def covers_the_range(name: str, process: Any, law: Any, radius: float) -> None:
    """A design on a process whose delay is known only to a range must hold on every delay of it: the
    LMIs above are posed at the nominal delay, so the law is certified over the range before it is
    returned, and refused (naming the delays it does not cover) if it is not."""
    if not isinstance(process, BatchProcess) or len(process.delays) < 2:
        return
    from ..analysis.certificates import certify
    from ..laws import DirectLaw, IndirectLaw

    # a loop unstable within the trial at a delay is not certified there: said at once, without the
    # certificate (seconds at tau = 10, for every refusal of a law of the paper's structure)
    bad = unstable_delays(process, law)
    why = " (its loop within the trial is unstable there)" if bad else ""
    if not bad:
        part = "all" if isinstance(law, (IndirectLaw, DirectLaw)) else "inner"
        cert = certify(process, law, radius=radius, part=part, search=False, level=False)
        if cert.certified:
            return
        bad = sorted(d for d, v in cert.delays.items() if not v.certified)
    raise InfeasibleDesignError(
        f"{name}: the law designed for the nominal delay {process.tau} is not certified on the delays {bad}{why} of"
        f" the process's range {process.delays[0]}..{process.delays[-1]} (radius {radius:g}); the paper's"
        " structure has no law for a delay error: ilc.design_over_delays designs one over the range",
        status=Status.RANGE_NOT_COVERED)


def recorded(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Run a design function, time it, and keep the warnings it raised on the result.

    The warnings (for example a minimum approached but not attained, ERRATA A9) are
    emitted again to the caller as well, so nothing is hidden.
    """
    signature = inspect.signature(fn)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        caught: list = []
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                design = fn(*args, **kwargs)
        finally:
            for w in caught:
                # the original module, so that the caller's warning filters apply as they would have
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, module=_module_of(w.filename))
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        law = design.law
        if bound.arguments.get("model") == "causal" and law.tau is None:
            # designed on the loop that runs with the process's nominal delay: the law keeps that
            # delay, so that its predictor is never rebuilt for another one (gains designed on the
            # paper's delay-free model keep tau=None: they take the delay of the process they run on)
            law = law.with_tau(bound.arguments["process"].tau)
        covers_the_range(fn.__name__, bound.arguments["process"], law, design.radius)
        return dataclasses.replace(design, law=law, warnings=tuple(str(w.message) for w in caught),
                                   elapsed=time.perf_counter() - t0)

    # the design's own name, docstring and module: doctest collects a function's Examples only from
    # the module it says it belongs to (with this module's name they never ran)
    functools.update_wrapper(wrapper, fn)
    return wrapper


def ilc_design(process: BatchProcess, law: Any, sol: LMISolution, *, lmi: str, radius: float, disturbance: str,
               level: str | None = None, checks: dict[str, bool] | None = None,
               measures: dict[str, float] | None = None, model: str = "delay_free") -> Design:
    """The result of a learning-law design (Theorems 2-4, (66)/(68)/(70)), after its independent checks.

    ``level`` names the certified level (``"gamma"`` or ``"gamma_d"``) that (45) / (70) minimise, for a
    design against a non-repetitive disturbance (the only one that has one); ``checks`` are the design's
    own checks, run before the common ones.
    """
    nonrep = disturbance == "nonrepetitive"
    gamma = float(np.sqrt(sol.values["rho"].reshape(-1)[0])) if nonrep else None
    # Spectral and frequency tests only: the design itself is already an LMI certificate.
    analysis = stability_along_trial(process, law, radius=radius, lyapunov=False, model=model)
    checks = dict(checks or {})
    checks["stable along the trial (nominal)"] = analysis.nominal.stable
    if radius > 0:
        checks["stable along the trial over the uncertainty set"] = analysis.stable
    if gamma is not None:
        checks[f"2D H-infinity (frequency grid) <= {level}"] = bool(analysis.nominal.hinf_2d <= gamma * (1 + 1e-6))
    require_checks(checks, lmi)
    return Design(law=law, lmi=lmi, radius=radius, gamma=gamma, certificate=sol.certificate, checks=checks,
                  solution=sol, closed_loop=law.repetitive_form(process, model=model).trial_map(process.plant.dt),
                  disturbance=disturbance, analysis=analysis, measures=dict(measures or {}))
