"""An experiment that measures its plant's delay and switches to a law designed for it.

The experiment starts with a law certified over the process's whole delay range (a filtered law of
:func:`~ilc_control.design_over_delays`: slow, with a floor, but stable at every delay of the range).
After the first trial whose commands excite the plant, the delay is estimated from that trial's records
(the commands issued from ``t = -tau`` and the outputs measured; ARX least squares, the closed-loop
interval without the correlation check, level 0.01). If the data pin it to one delay of the range,
a law of the same scheme is designed for it on the delay-free model (indirect: Theorem 1 at radius 0,
then the PD law of the fastest certified nominal contraction, ``objective="nominal_rate"``; direct: (60)
for that objective on the nominal plant), given the predictor of that delay, certified at that delay,
and run from the next trial on, its profile starting from zero (the plant at rest: that trial's RMS is
trial 0's). The switch is kept in the store with the trial it followed, so a resumed experiment runs the
same law.

Two results are kept for the next experiment on the same process (in this Python process): the starting
law's certificate over the range, and the delay-free design. Both are deterministic functions of the
process and the law (keyed by their full JSON form), and the reproduction's sixteen plants would
otherwise pay for them sixteen times.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np

from ..analysis.estimate import estimate_delay
from ..exceptions import DesignError, InsufficientDataError
from .runtime import Runtime

__all__ = ["ADAPT_LEVEL", "check_adaptable", "switch_law"]

#: the level of the likelihood-ratio interval the switch needs to hold a single delay
ADAPT_LEVEL = 0.01

#: the results kept (see the module's docstring), each by its JSON key; at most _KEPT of each
_uncovered: dict[str, list[int]] = {}
_designed: dict[str, dict[str, Any]] = {}
_KEPT = 16


def _key(*objects: Any) -> str:
    return json.dumps([o.to_dict() for o in objects], sort_keys=True)


def _keep(memo: dict[str, Any], key: str, value: Any) -> Any:
    if len(memo) >= _KEPT:
        memo.pop(next(iter(memo)))
    memo[key] = value
    return value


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
    key = _key(process, runtime.law)
    bad = _uncovered.get(key)
    if bad is None:
        cert = certify(process, runtime.law, radius=0.0, search=False, level=False)
        bad = _keep(_uncovered, key, sorted(d for d, v in cert.delays.items() if not v.certified))
    if bad:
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
    from ..laws import DirectLaw, law_from_dict

    d = est.delay
    proc_d = dataclasses.replace(process, tau=d, tau_range=None, delay_varies="constant")
    # the gains are designed on the delay-free model and given the predictor of length d: on the model that
    # predictor makes the loop at delay d the delay-free loop, its output d samples later, so the gains do
    # not depend on d (the paper's own route), and the certificate below judges the loop that runs at d.
    # The LMIs on the loop at d grow with its register: at delay 14 of the case study 24.4 s, against 0.5 s
    # here, for the same certified rate (0.0127) and gains equal to 4 digits
    direct = isinstance(runtime.law, DirectLaw)
    nominal = dataclasses.replace(process, tau_range=None, delay_varies="constant")     # of its delay-free model
    key = _key(nominal) + ("direct" if direct else "indirect")
    if key not in _designed:
        try:
            if direct:          # the direct scheme's own: (60), nominal plant, fastest rate
                found = design_direct_ilc(nominal, disturbance="none", objective="nominal_rate", model="delay_free").law
            else:
                inner = design_inner_loop(nominal, radius=0.0, model="delay_free")
                found = design_indirect_ilc(nominal, inner, objective="nominal_rate", model="delay_free").law
        except DesignError as exc:
            return None, {"reason": f"no law designed for delay {d}: {exc}", "interval": [lo, hi]}
        _keep(_designed, key, found.to_dict())
    law = law_from_dict(_designed[key]).with_tau(d)
    cert = certify(proc_d, law, radius=0.0, search=False, level=False)
    if not cert.certified:
        return None, {"reason": f"the law designed for delay {d} is not certified there", "interval": [lo, hi]}
    fresh = Runtime(law, process, u_min=runtime.u_min, u_max=runtime.u_max, feedback_trial0=runtime.feedback_trial0)
    state = fresh.state()
    state["trial"], state["rms"] = runtime.trial, list(runtime.rms)     # the trials go on
    return Runtime.from_state(state, process), {"delay": d, "interval": [lo, hi], "law": law.to_dict()}
