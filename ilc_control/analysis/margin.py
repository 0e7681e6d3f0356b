"""The delay margin: the plant delays around the law's own over which the law is certified."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from .._progress import long_running
from .._validation import as_int, choice
from ..laws import DirectLaw, InnerLaw, as_law
from ..model.process import DELAY_VARIES
from .certificates import certify
from .delay import DelayVerdict

__all__ = ["DelayMargin", "delay_margin"]


@dataclass(frozen=True)
class DelayMargin:
    """What :func:`delay_margin` found: the certified interval ``[lo, hi]`` around the law's delay,
    and the nearest delay on each side that is not certified, with its verdict."""

    law_tau: int
    lo: int | None
    hi: int | None
    below: DelayVerdict | None
    above: DelayVerdict | None
    verdicts: dict[int, DelayVerdict] = field(default_factory=dict)

    @property
    def interval(self) -> tuple[int, int] | None:
        return None if self.lo is None or self.hi is None else (self.lo, self.hi)

    def __repr__(self) -> str:
        if self.interval is None:
            return f"DelayMargin(law designed for tau={self.law_tau}: NOT certified at its own delay)"
        edge = [f"{v.delay}: {'destabilising witness' if v.witness is not None else 'not certified'}"
                for v in (self.below, self.above) if v is not None]
        return (f"DelayMargin(law designed for tau={self.law_tau}: certified for delays {self.lo}..{self.hi}"
                + (f"; {', '.join(edge)}" if edge else "") + ")")


@long_running("delay_margin")
def delay_margin(process: Any, law: Any, *, radius: float | None = None, varies: str = "constant",
                 part: str = "all", limit: int | None = None, seed: int = 0) -> DelayMargin:
    """The largest interval of plant delays ``[lo, hi]`` containing the law's own over which the law
    is certified, and the nearest delay on each side that is not (with a destabilising witness where
    the search finds one).

    Each delay tried costs one certificate (:func:`~ilc_control.certify` at that delay); the scan
    stops at the first failure on each side, or at ``limit`` samples from the law's delay (default:
    the whole trial). ``varies`` as the process's ``delay_varies``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> ilc.delay_margin(proc, ilc.cases.paper_gains(1, "indirect").with_tau(4), radius=0).interval
    (4, 4)
    """
    # checked before the first certificate: a bad ``varies`` would otherwise surface only after the scan
    choice("varies", varies, DELAY_VARIES)
    base = as_law(law, (InnerLaw, DirectLaw), name="law")
    tau_c = base.design_tau(process)
    limit = process.alpha if limit is None else as_int("limit", limit, minimum=0)

    def verdict(d: int) -> DelayVerdict:
        proc_d = dataclasses.replace(process, tau=d, tau_range=None, delay_varies="constant")
        cert = certify(proc_d, base.with_tau(tau_c), radius=radius, part=part, seed=seed, level=False)
        return cert.delays[d]

    verdicts: dict[int, DelayVerdict] = {tau_c: verdict(tau_c)}
    if not verdicts[tau_c].certified:
        return DelayMargin(tau_c, None, None, None, None, verdicts)
    lo = hi = tau_c
    below = above = None
    while lo > 0 and tau_c - lo < limit:
        v = verdicts[lo - 1] = verdict(lo - 1)
        if not v.certified:
            below = v
            break
        lo -= 1
    while hi < process.alpha and hi - tau_c < limit:
        v = verdicts[hi + 1] = verdict(hi + 1)
        if not v.certified:
            above = v
            break
        hi += 1
    if varies != "constant" and (lo, hi) != (tau_c, tau_c):
        # a delay that moves from trial to trial needs one certificate over the whole interval:
        # shrink it from the side of the worse bound until that certificate holds
        while (lo, hi) != (tau_c, tau_c):
            rng = dataclasses.replace(process, tau=tau_c, tau_range=(lo, hi), delay_varies=varies)
            if certify(rng, base.with_tau(tau_c), radius=radius, part=part, seed=seed, level=False).certified:
                break
            if hi - tau_c >= tau_c - lo:
                hi -= 1
            else:
                lo += 1
    return DelayMargin(tau_c, lo, hi, below, above, verdicts)
