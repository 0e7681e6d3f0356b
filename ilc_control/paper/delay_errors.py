"""The paper's laws on a plant whose delay is not the one they were run with.

Every law of the reproduction (the published gains and the corrected-LMI designs, Cases 1-3, both
laws) is bound to the delay it runs at in Section 5 (tau = 4 and 10: ``law.with_tau(tau)``, the
predictor of that length) and run on the nominal plant, without disturbance, for every true delay
``tau - 3 .. tau + 4``: the kernel with the plant's own delay (``run(..., delay=d)``). What the
paper does not address, reported with numbers: a law "tolerates" a delay when the RMS after the
trials is below 5 % of trial 0's and no trial's RMS is above trial 0's (the targets of a delay-robust
design).

Beside them, in the full run, the laws :func:`~ilc_control.design_over_delays` certifies over a range of
delays (3..6 at tau = 4, 8..12 at tau = 10): an indirect law (the paper's Case 1 inner loop detuned) and
a direct one (the paper's Case 2 direct gains (66) detuned), run on the same plants: what a law designed
for the range does where the paper's do not. (The adaptive experiment, which measures the delay and
switches laws, redesigns for each plant: 1-9 s per delay at tau 4, 4-51 s at tau 10, more than the full
run's budget holds for sixteen plants; its numbers are measured in ``benchmarks/bench_delay.py``.)
"""

from __future__ import annotations

import dataclasses
import warnings
from functools import partial
from typing import Any

import numpy as np

from ..exceptions import DivergenceWarning
from ..sim.loop import DirectILCLoop, ILCLoop
from . import cases

__all__ = ["delay_errors", "range_tasks", "range_key", "OFFSETS", "TOLERATES", "DELAY_TRIALS", "RANGES", "RANGE_GAINS"]

#: the true delays tried, relative to the law's
OFFSETS = tuple(range(-3, 5))
#: the RMS after the trials, relative to trial 0, below which a law tolerates the delay
TOLERATES = 0.05
#: trials run at the least, also by a quick reproduction (0.5 s): a law that diverges slowly under a
#: delay error (Case 2's direct gains: RMS 248 -> 4.4 at trial 8, 2.2e3 at trial 30) looks tolerant
#: after a few
DELAY_TRIALS = 30
#: the delay ranges the range-robust laws are designed for, by nominal delay
RANGES = {4: (3, 6), 10: (8, 12)}
#: the paper's gains each kind of range-robust law detunes: (case, kind)
RANGE_GAINS = {"indirect": (1, "indirect"), "direct": (2, "direct")}


def _row(law: Any, kind: str, tau: int, trials: int) -> dict[str, Any]:
    proc = cases.injection_molding(tau=tau)
    Loop = ILCLoop if kind == "indirect" else DirectILCLoop
    return _runs(Loop(proc, law.with_tau(tau)), tau, trials)


def _runs(loop: Any, tau: int, trials: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for off in OFFSETS:
        d = tau + off
        with np.errstate(over="ignore", invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", DivergenceWarning)   # the numbers say it
            rms = loop.run(trials, delay=d, keep="rms").rms
        first, final = float(rms[0]), float(rms[-1])
        finite = bool(np.all(np.isfinite(rms)))
        out[str(d)] = {"rms_trial0": first, "rms_final": final if np.isfinite(final) else None,
                       "rms_max": float(np.max(rms)) if finite else None,
                       "tolerates": bool(finite and final <= TOLERATES * first and np.max(rms[1:]) <= first)}
    return out


def range_row(tau: int, trials: int, kind: str = "indirect") -> dict[str, Any]:
    """The range-robust law of ``kind`` at nominal delay ``tau``: its range, the delay its controller is built
    for, whether it is certified over the range, and its runs on every delay of :data:`OFFSETS` (as
    :func:`delay_errors`' rows)."""
    from ..design.delay_range import design_over_delays

    proc = dataclasses.replace(cases.injection_molding(tau=tau), tau_range=RANGES[tau])
    rd = design_over_delays(proc, cases.paper_gains(*RANGE_GAINS[kind]), trials=trials)
    # the runs reach past the range the law is certified for: the process states the delays simulated
    span = dataclasses.replace(proc, tau_range=(tau + OFFSETS[0], tau + OFFSETS[-1]))
    Loop = ILCLoop if kind == "indirect" else DirectILCLoop
    return {"range": list(RANGES[tau]), "design_tau": int(rd.law.design_tau(proc)), "certified": bool(rd.certificate.certified),
            "kind": kind, "tau": tau, "runs": _runs(Loop(span, rd.law), tau, trials)}


def range_key(tau: int, kind: str) -> str:
    """The key of a range-robust law's row in the table: ``tau{t}`` for the indirect law (as before the
    direct one existed), ``direct/tau{t}`` for the direct one."""
    return f"tau{tau}" if kind == "indirect" else f"{kind}/tau{tau}"


def range_tasks(trials: int, *, quick: bool) -> list[tuple[str, Any]]:
    """The range-robust laws' rows as a pool's tasks (none in a quick run: four range designs, about 14 s of
    a worker)."""
    return [] if quick else [(f"range-robust {kind} law, tau = {tau}", partial(range_row, tau, trials, kind))
                             for tau in RANGES for kind in RANGE_GAINS]


def delay_errors(objects: dict, trials: int, ranges: dict | None = None) -> dict[str, Any]:
    """The table: ``rows`` keyed ``case{c}/{law}/{paper|designed}/tau{t}``, each delay's ``rms_trial0``,
    ``rms_final`` (after ``trials`` trials; None if it overflowed), ``rms_max`` and ``tolerates``;
    ``ranges`` (:func:`range_key` -> :func:`range_row`) when the range-robust laws were run."""
    rows = {}
    for tau in (4, 10):
        for case in (1, 2, 3):
            for kind in ("indirect", "direct"):
                for gains in ("paper", "designed"):
                    law = cases.paper_gains(case, kind) if gains == "paper" else objects[(case, kind)]
                    law = getattr(law, "law", law)
                    rows[f"case{case}/{kind}/{gains}/tau{tau}"] = _row(law, kind, tau, trials)
    table = {"offsets": list(OFFSETS), "tolerance": TOLERATES, "trials": trials, "rows": rows}
    if ranges:
        table["ranges"] = ranges
    return table
