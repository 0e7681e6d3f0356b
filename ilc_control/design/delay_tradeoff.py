"""What robustness to a delay error costs: the certified delay range against the learning's speed and
the error it leaves.

One :func:`~ilc_control.design_over_delays` per half-width ``w`` of the range ``tau - w .. tau + w``
around the process's nominal delay; each design is certified over its range (or the range has no
law of that structure, the row says why). A wider range takes a slower learning filter and a smaller
gain: the learning settles later and on a higher floor, the trade Bristow, Tharayil and Alleyne
(IEEE Control Systems Magazine 26(3), 2006) describe for the Q-filter, here measured on each delay of
each range from the exact finite-trial map.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._progress import long_running
from .._validation import as_int
from ..exceptions import InfeasibleDesignError
from .delay_range import RangeDesign, design_over_delays

__all__ = ["DelayTradeoff", "delay_tradeoff", "SETTLED"]

#: a trial has settled when its RMS is within this factor of the error the filter leaves at its delay
SETTLED = 1.1


@dataclass(frozen=True)
class DelayTradeoff:
    """The certified delay range against learning speed and converged error, one row per half-width.

    Each row: ``width``; ``delays`` ``(lo, hi)``; ``certified``; ``design`` (the
    :class:`~ilc_control.design.RangeDesign`, None where the range has no certified law); ``converged``
    (the largest error over the range that the filter leaves, RMS (57)); ``rms_after`` (the largest RMS
    after ``trials`` trials); ``settled`` (the most trials any delay needs to come within
    :data:`SETTLED` of its converged error, None if one does not within ``trials``); ``trials_to_1pct``
    (the most trials to 1 % of the reference's peak, None if a delay never gets there); ``seconds``;
    ``message`` (why a range failed). ``reference_level``: the reference's RMS, for relative figures.
    """

    tau: int
    trials: int
    rows: tuple[dict[str, Any], ...]
    reference_level: float

    @property
    def widest(self) -> int | None:
        """The widest half-width certified with every narrower one (None if not even the nominal delay)."""
        best = None
        for row in self.rows:
            if not row["certified"]:
                break
            best = row["width"]
        return best

    def to_dict(self) -> dict[str, Any]:
        return {"tau": self.tau, "trials": self.trials, "reference_level": self.reference_level,
                "rows": [{k: (v.to_dict() if isinstance(v, RangeDesign) else v) for k, v in row.items()}
                         for row in self.rows]}

    def plot(self, *, unit: str | None = None) -> Any:
        """The converged error and the trials to settle against the certified half-width; a
        :class:`control.ControlPlot`. ``unit``: the output's unit (e.g. ``"bar"``)."""
        import matplotlib.pyplot as plt

        from ..plot import control_plot
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(8, 3.2), layout="constrained")
        ok = [r for r in self.rows if r["certified"]]
        w = [r["width"] for r in ok]
        a1.plot(w, [r["converged"] for r in ok], "o-", label="converged error (worst delay)")
        a1.plot(w, [r["rms_after"] for r in ok], "s--", label=f"after {self.trials} trials")
        a1.axhline(0.01 * self.reference_level, color="0.5", ls=":", label="1 % of the reference level")
        a1.set_ylabel("RMS tracking error" + (f" [{unit}]" if unit else ""))
        a1.legend(loc="upper left", fontsize="small")
        settled = [np.nan if r["settled"] is None else r["settled"] for r in ok]
        a2.plot(w, settled, "o-", color="C2", label=f"trials to within {SETTLED:g}x the floor")
        a2.set_ylabel("trials (worst delay)")
        a2.legend(loc="upper left", fontsize="small")
        failed = [r["width"] for r in self.rows if not r["certified"]]
        for ax in (a1, a2):
            ax.set_xlabel(f"certified delay range tau {self.tau} +- w [samples]")
            ax.set_xticks([r["width"] for r in self.rows])
            if failed:
                ax.axvline(min(failed), color="C3", ls=":", label="no certified law")
        fig.suptitle("what robustness to a delay error costs")
        return control_plot([[a1, a2]], fig)


@long_running("delay_tradeoff")
def delay_tradeoff(process: Any, inner: Any = None, *, widths: Any = (0, 1, 2, 3), trials: int = 30) -> DelayTradeoff:
    """The certified delay range ``tau - w .. tau + w`` against the learning's speed and converged error.

    Parameters
    ----------
    process : BatchProcess
        Its nominal ``tau``, and ``delay_varies`` ("constant", "trial" or "sample", as
        :func:`~ilc_control.design_over_delays` takes it) for every range.
    inner : optional
        The inner loop each range detunes (as :func:`~ilc_control.design_over_delays`).
    widths : sequence of int
        Half-widths, increasing, from 0; a range is cut at delay 0.
    trials : int
        The trial after which the RMS is reported (and the horizon of "settled").

    Examples
    --------
    >>> import ilc_control as ilc
    >>> t = ilc.delay_tradeoff(ilc.cases.injection_molding(tau=4), ilc.cases.paper_gains(1, "indirect"), widths=(0, 1))
    >>> [r["delays"] for r in t.rows], t.widest
    ([(4, 4), (3, 5)], 1)
    >>> bool(t.rows[0]["converged"] < t.rows[1]["converged"])    # the wider range leaves more error
    True
    """
    trials = as_int("trials", trials, minimum=1)
    if isinstance(widths, (str, bytes)) or np.ndim(widths) != 1 or len(widths) == 0:
        raise TypeError(f"widths: expected a sequence of half-widths, got {widths!r}")
    ws = [as_int("widths", w, minimum=0) for w in widths]
    if ws != sorted(set(ws)):
        raise ValueError(f"widths: expected increasing half-widths without repeats, got {list(widths)!r}")
    tau = process.tau
    if tau + ws[-1] > process.alpha:
        raise ValueError(f"widths: tau + {ws[-1]} = {tau + ws[-1]} is longer than the trial (alpha ="
                         f" {process.alpha}); give smaller half-widths")
    rows = []
    for w in ws:
        lo, hi = max(0, tau - w), tau + w
        t0 = time.perf_counter()
        row: dict[str, Any] = {"width": w, "delays": (lo, hi), "certified": False, "design": None,
                               "converged": None, "rms_after": None, "settled": None, "trials_to_1pct": None,
                               "message": ""}
        try:
            rd = design_over_delays(dataclasses.replace(process, tau_range=(lo, hi)), inner, trials=trials)
        except InfeasibleDesignError as exc:
            row.update(message=str(exc), seconds=time.perf_counter() - t0)
            rows.append(row)
            continue
        per = rd.delays.values()
        settle = [next((k for k, x in enumerate(d["rms"]) if x <= SETTLED * d["converged_rms"]), None) for d in per]
        hits = [d["trials_to_1pct"] for d in per]
        row.update(certified=bool(rd.certificate.certified), design=rd,
                   converged=max(d["converged_rms"] for d in per), rms_after=max(d["rms"][trials] for d in per),
                   settled=None if None in settle else max(s for s in settle if s is not None),
                   trials_to_1pct=None if None in hits else max(h for h in hits if h is not None),
                   seconds=time.perf_counter() - t0)
        rows.append(row)
    return DelayTradeoff(tau=tau, trials=trials, rows=tuple(rows), reference_level=float(process.reference_level))
