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
for the range does where the paper's do not. Then the adaptive experiment (``Experiment(...,
adapt_delay=True)``, on a plant with its own delay register; in the full run, or with ``adaptive=True``):
it starts with the direct law certified over :data:`ADAPT_RANGES`, estimates the delay from its first
trial and switches to (60) designed for it. Its switches design once on the delay-free model and certify
at each plant's delay (:mod:`ilc_control.deploy.adapt`), about 10 s of a worker at each nominal delay;
designed on the loop at each delay, they took 28 s and 61 s, more than the full run's budget held.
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

__all__ = ["delay_errors", "range_tasks", "range_key", "adaptive_row", "OFFSETS", "TOLERATES", "DELAY_TRIALS", "RANGES",
           "RANGE_GAINS", "ADAPT_RANGES"]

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
#: the delay ranges the adaptive experiment starts over, by nominal delay (2..8 at tau 4: the issue's target)
ADAPT_RANGES = {4: (2, 8), 10: (8, 14)}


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
            out[str(d)] = _verdict(loop.run(trials, delay=d, keep="rms").rms)
    return out


def _verdict(rms: np.ndarray) -> dict[str, Any]:
    first, final = float(rms[0]), float(rms[-1])
    finite = bool(np.all(np.isfinite(rms)))
    # a trial that starts from rest again (the adaptive experiment's after its switch) is trial 0 to round-off
    return {"rms_trial0": first, "rms_final": final if np.isfinite(final) else None,
            "rms_max": float(np.max(rms)) if finite else None,
            "tolerates": bool(finite and final <= TOLERATES * first and np.max(rms[1:]) <= first * (1 + 1e-9))}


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


def adaptive_row(tau: int, trials: int, start: Any = None, delays: Any = None) -> dict[str, Any]:
    """The adaptive experiment at nominal delay ``tau`` on a plant of every true delay of :data:`OFFSETS`
    (or ``delays``), each with its own register: from ``start`` (default the direct law
    :func:`~ilc_control.design_over_delays` certifies over :data:`ADAPT_RANGES`), ``trials`` trials each; as
    :func:`range_row`'s rows, with the delay each switched to (None: no switch)."""
    from ..deploy.experiment import Experiment
    from ..design.delay_range import design_over_delays
    from ..exceptions import ModelWarning
    from ..model import add_input_delay

    proc = dataclasses.replace(cases.injection_molding(tau=tau), tau_range=ADAPT_RANGES[tau])
    law = (design_over_delays(proc, cases.paper_gains(*RANGE_GAINS["direct"]), trials=trials).law
           if start is None else start)
    runs: dict[str, Any] = {}
    for d in ((tau + off for off in OFFSETS) if delays is None else delays):
        ex = Experiment(law, proc, add_input_delay(proc.plant, int(d)), contains_delay=True, adapt_delay=True)
        with np.errstate(over="ignore", invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", DivergenceWarning)      # the numbers say it
            warnings.simplefilter("ignore", ModelWarning)
            rms = ex.run(trials).rms
        switch = ex.switch or {}
        runs[str(d)] = {**_verdict(rms), "switched_to": switch.get("delay")}
    return {"range": list(ADAPT_RANGES[tau]), "design_tau": int(law.design_tau(proc)), "certified": True,
            "kind": "adaptive", "tau": tau, "runs": runs}


def range_key(tau: int, kind: str) -> str:
    """The key of a range-robust law's row in the table: ``tau{t}`` for the indirect law (as before the
    direct one existed), ``direct/tau{t}`` for the direct one."""
    return f"tau{tau}" if kind == "indirect" else f"{kind}/tau{tau}"


def range_tasks(trials: int, *, quick: bool, adaptive: bool = False) -> list[tuple[str, Any]]:
    """The range-robust laws' rows as a pool's tasks (none in a quick run: four range designs, about 14 s of
    a worker), and with ``adaptive`` the adaptive experiment's (about 10 s of a worker at tau 4, 12 s at
    tau 10)."""
    tasks = [] if quick else [(f"range-robust {kind} law, tau = {tau}", partial(range_row, tau, trials, kind))
                              for tau in RANGES for kind in RANGE_GAINS]
    # the longer one first: the pool's other worker takes the rest meanwhile
    return tasks + ([(f"adaptive experiment, tau = {tau}", partial(adaptive_row, tau, trials))
                     for tau in sorted(ADAPT_RANGES, reverse=True)] if adaptive else [])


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
