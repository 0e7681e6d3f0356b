"""An experiment that measures its plant's delay and switches to a law designed for it.

The experiment starts with a law certified over the process's whole delay range (a filtered law of
:func:`~ilc_control.design_over_delays`: slow, with a floor, but stable at every delay of the range).
After the first trial whose commands excite the plant, the delay is estimated from that trial's records
(the commands issued from ``t = -tau`` and the outputs measured; ARX least squares, the closed-loop
interval without the correlation check, level 0.01). If the data pin it to one delay of the range,
a law of the same scheme is designed for it on the model (indirect: Theorem 1 at radius 0, then the PD
law of the fastest certified nominal contraction, ``objective="nominal_rate"``; direct: (60) for that
objective on the nominal plant), certified at that delay, and run from the next trial on, its profile
starting from zero (the plant at rest: that trial's RMS is trial 0's). The switch is kept in the store
with the trial it followed, so a resumed experiment runs the same law.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..analysis.estimate import estimate_delay
from ..exceptions import DesignError, InsufficientDataError
from .runtime import Runtime

__all__ = ["ADAPT_LEVEL", "check_adaptable", "switch_law"]

#: the level of the likelihood-ratio interval the switch needs to hold a single delay
ADAPT_LEVEL = 0.01


def check_adaptable(process: Any, runtime: Runtime) -> None:
    """Refuse what the adaptation cannot do: a direct law, a process of one delay, a law not certified over
    the range."""
    from ..analysis.certificates import certify       # here: an experiment that does not adapt loads no solver
    from ..laws import DirectLaw, IndirectLaw

    if not isinstance(runtime.law, (IndirectLaw, DirectLaw)):
        raise TypeError("adapt_delay: expected an indirect or a direct law (the designs it switches to are of"
                        f" its scheme), got a {type(runtime.law).__name__}")
    if len(process.delays) < 2:
        raise ValueError(f"adapt_delay: the process states one delay ({process.tau}): give it tau_range=(lo, hi)")
    cert = certify(process, runtime.law, radius=0.0, search=False, level=False)
    if not cert.certified:
        bad = sorted(d for d, v in cert.delays.items() if not v.certified)
        raise ValueError(f"adapt_delay: the law the experiment starts with must be certified over the process's"
                         f" delays {process.delays[0]}..{process.delays[-1]}; it is not at {bad}."
                         " ilc.design_over_delays(process) designs one")


def switch_law(process: Any, runtime: Runtime, issued: np.ndarray, measured: np.ndarray,
               ) -> tuple[Runtime | None, dict[str, Any]]:
    """After a trial: ``(runtime of the law for the estimated delay, the switch record)``, or ``(None, why)``
    where the data do not pin one delay of the range or no law for it is certified.

    ``issued``: the commands issued from ``t = -tau`` (the law's delay), ``measured``: the outputs at the
    same samples (the plant at rest at ``-tau``)."""
    top = max(runtime.law.design_tau(process), process.delays[-1]) + 3
    try:
        est = estimate_delay(issued.T, (measured - measured[0]).T, process, candidates=range(0, top + 1),
                             level=ADAPT_LEVEL, cross_check=False)
    except InsufficientDataError as exc:        # trial 0 of a set-point law: nothing issued yet
        return None, {"reason": str(exc)}
    lo, hi = est.interval
    if lo != hi or est.delay not in process.delays:
        return None, {"reason": f"the data allow delays {lo}..{hi}, not one delay of the range"
                                f" {process.delays[0]}..{process.delays[-1]}", "interval": [lo, hi]}
    from ..analysis.certificates import certify
    from ..design.direct import design_direct_ilc
    from ..design.indirect import design_indirect_ilc
    from ..design.inner import design_inner_loop
    from ..laws import DirectLaw

    d = est.delay
    proc_d = dataclasses.replace(process, tau=d, tau_range=None, delay_varies="constant")
    try:
        if isinstance(runtime.law, DirectLaw):     # the direct scheme's own: (60), nominal plant, fastest rate
            law = design_direct_ilc(proc_d, disturbance="none", objective="nominal_rate").law
        else:
            inner = design_inner_loop(proc_d, radius=0.0)
            law = design_indirect_ilc(proc_d, inner, objective="nominal_rate").law
    except DesignError as exc:
        return None, {"reason": f"no law designed for delay {d}: {exc}", "interval": [lo, hi]}
    cert = certify(proc_d, law, radius=0.0, search=False, level=False)
    if not cert.certified:
        return None, {"reason": f"the law designed for delay {d} is not certified there", "interval": [lo, hi]}
    fresh = Runtime(law, process, u_min=runtime.u_min, u_max=runtime.u_max, feedback_trial0=runtime.feedback_trial0)
    state = fresh.state()
    state["trial"], state["rms"] = runtime.trial, list(runtime.rms)     # the trials go on
    return Runtime.from_state(state, process), {"delay": d, "interval": [lo, hi], "law": law.to_dict()}
