"""A law for a delay known only to a range: a detuned feedback and a filtered learning law.

The paper's structure cannot survive a delay error (the inner loop is unstable one sample off, and
the PD law (23) has, for a plant of a longer delay than the law's, a lifted map with every eigenvalue
1). What the ILC literature does instead (Bristow, Tharayil, Alleyne, IEEE Control Systems Magazine
26(3), 2006, Sections "Robustness" and "Q-filter"): trade tracking for robustness with a low-pass
learning filter ``Q`` and a learning lead. Here:

* the loop within the trial: the given gains (default: Theorem 1's inner loop designed for the
  nominal delay; or a direct law's ``Ld, Kd1``) with the feedback and the observer scaled down until
  the loop is stable for every delay of the range;
* the learning: ``v_k+1 = Q (v_k + K e_k(t + l))`` of the learnt profile (the indirect law's
  set-point, ``K = K3``; the direct law's feed-forward, the command less ``Kd1 x_p``, ``K = Kd2``) with
  ``K`` a fraction of the inverse of the loop's static gain, ``l`` the lead, ``Q = F^T F`` the
  zero-phase first-order filter;
* every candidate of a small grid judged by the exact finite-trial map of each delay
  (:func:`~ilc_control.analysis.delay.learning_map`): for a delay constant over the trials
  ``rho < 1``, for one that changes from trial to trial ``||.||_2 < 1``; among those, the one of the
  lowest worst-case RMS after ``trials`` trials (the lifted recursion from rest; the grid read in that
  order only as far as needed, each loop first bounded by the range's ends: :func:`_in_rank_order`),
  then certified by :func:`~ilc_control.analysis.certificates.certify` (the robust-stability LMI within
  the trial at every delay, the lifted map along it).

This is a search over a few structured parameters, each candidate checked exactly; it is not an
LMI synthesis over the delay vertices (the output-feedback problem with a common Lyapunov function is
bilinear). The design is for the nominal plant (``Delta = 0``); ``certify`` at a radius judges the law
it returns with the lifted small-gain test along the trial (:mod:`ilc_control.analysis.delay_robust`).
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import time
from collections.abc import Iterable
from typing import Any

import numpy as np

from .._progress import long_running
from .._blas import blas_threads_limited
from .._validation import as_int
from ..analysis.certificates import certify
from ..analysis.delay import setpoint_map
from ..exceptions import InfeasibleDesignError, Status
from ..laws import DirectLaw, InnerLaw, as_law
from .moving_range import design_moving
from .range_parts import OBSERVER_SCALES, SCALES, RangeDesign, _learning, _lifted, _result, _stable_loops, _static_gain
from .range_rank import _worst_rms

__all__ = ["design_over_delays", "RangeDesign", "SCALES", "OBSERVER_SCALES", "FILTER_POLES", "GAINS"]

#: the learning filter's poles tried; none is not among them: without a filter the PD law's lifted map on a
#: plant of a longer delay than the law's has every eigenvalue 1, and one of a shorter delay (measured on
#: the case study over 3..6) a radius above 1 for every gain of a grid
FILTER_POLES = (0.3, 0.5, 0.7)
#: a delay changing between trials: the candidates whose maps contract but not in one norm that go to
#: certify (its common and switched Lyapunov functions) before the norm alone judges the rest
PAST_ONE_NORM = 4
#: K3 as these fractions of the inverse of the inner loop's static gain
GAINS = (0.3, 0.6, 0.9)


@long_running("design_over_delays")
def design_over_delays(process: Any, inner: Any = None, *, trials: int = 30) -> RangeDesign:
    """A law certified for every delay of ``process.tau_range`` (see the module's text): indirect, or
    direct where ``inner`` is a direct law.

    Parameters
    ----------
    process : BatchProcess
        Its ``tau_range`` the delays to cover, ``delay_varies`` "constant" (each delay's own
        lifted map, ``rho < 1``) or "trial" (one quadratic function of the learnt profile decreasing at
        every delay's map: the 2-norm, else, for the first few candidates, a common or switched Lyapunov
        function, as :func:`~ilc_control.certify` judges; such a law converges whatever the delay of
        each trial, but its error may first grow for a few trials, which the 2-norm does not allow), or
        "sample" (a delay that may change at every sample: one norm for every delay sequence, the sector
        test of :mod:`ilc_control.analysis.moving_delay`; a shorter search on slower laws, that of
        :mod:`ilc_control.design.moving_range`).
    inner : InnerLaw, IndirectLaw, DirectLaw or a design result carrying one, optional
        The loop to detune (default: :func:`~ilc_control.design_inner_loop` at the nominal delay,
        radius 0). A direct law (the paper's (66), or :func:`~ilc_control.design_direct_ilc`'s) gives a
        direct law: its ``Ld, Kd1`` detuned, its learning filtered.
    trials : int
        The RMS after this many trials, worst over the range, chooses among the certified candidates.

    Raises
    ------
    InfeasibleDesignError
        No candidate is certified over the whole range (the message names the delays not covered; for
        ``"sample"``, the best sector test's value).

    Examples
    --------
    >>> import dataclasses, ilc_control as ilc
    >>> proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6))
    >>> rd = ilc.design_over_delays(proc, ilc.cases.paper_gains(1, "indirect"))
    >>> rd.certificate.certified, sorted(rd.delays)
    (True, [3, 4, 5, 6])
    >>> direct = ilc.design_over_delays(proc, ilc.cases.paper_gains(2, "direct"))
    >>> type(direct.law).__name__, direct.certificate.certified
    ('DirectLaw', True)
    """
    # one BLAS thread: the search is many 201 x 201 products, about as fast on one thread, and beside
    # other processes on the cores OpenBLAS's spinning threads made it many times slower (a lab's cell
    # beside the test suite; measured: benchmarks/RESULTS.md)
    with blas_threads_limited(1):
        return _design_over_delays(process, inner, trials)


def _design_over_delays(process: Any, inner: Any, trials: int) -> RangeDesign:
    t0 = time.perf_counter()
    trials = as_int("trials", trials, minimum=1)
    if inner is None:
        from .inner import design_inner_loop
        # at radius 0: the certificate over the range is for the nominal plant
        inner = design_inner_loop(dataclasses.replace(process, tau_range=None, delay_varies="constant"), radius=0.0)
    base = as_law(inner, (InnerLaw, DirectLaw), "inner").check(process)
    if getattr(base, "augmented", False):
        raise ValueError("inner: expected a law of the predictor structure (the augmented observer is sized for"
                         " one delay)")
    delays, T, p = process.delays, process.samples, process.n_outputs
    r = np.asarray(process.reference, dtype=float).reshape(T, p).reshape(-1)
    level = 0.01 * float(np.max(np.abs(r)))
    if process.delay_varies == "sample" and len(delays) > 1:
        return design_moving(process, base, trials, r, level, t0)
    loops = _stable_loops(process, base)
    cands = list(itertools.product(GAINS, range(delays[-1] - delays[0] + 2)))
    # a law is built only for the candidates the certification reaches
    ranked = (_learning(*parts) for parts in _in_rank_order(process, loops, cands, r, trials))
    return _first_certified(process, ranked, len(loops) * len(FILTER_POLES) * len(cands), r, trials, level, t0)


#: a bound from some of the delays is trusted to this fraction: the same RMS computed in another stack of
#: maps sums its products in another order
BOUND_ROUNDING = 1e-6


def _in_rank_order(process: Any, loops: list[Any], cands: list[tuple[float, int]], r: np.ndarray,
                   trials: int) -> Iterable[tuple[Any, np.ndarray, float, int]]:
    """Every candidate ``(loop, K, q, lead)`` of every loop, in the order of its worst RMS over the range after
    ``trials`` trials (equal RMS in the grid's order), each worst RMS computed at every delay, but only as far
    as the certification reads the order.

    The worst over the delays is at least the worst over some of them. Every loop is bounded by the
    range's longest delay first (1 of its 4-5 maps), then by its shortest; a loop is computed at every
    delay (the value that ranks, as the whole grid was ranked before) only when its bound could still put
    one of its candidates before the next in line. On the case study the worst RMS of all but at most one
    candidate of each grid was at an end, so the two ends' bound is the value, and of 29-49 loops one is
    computed at every delay (measured: benchmarks/RESULTS.md).
    """
    delays = process.delays
    stages = [[delays[-1]], [delays[0]], list(delays)]
    if len(delays) <= 2:                # the ends are the range: the shortest alone would be computed twice
        stages = stages[:1] + stages[2:] if len(delays) == 2 else [list(delays)]
    per = len(FILTER_POLES) * len(cands)
    maps: list[dict[int, np.ndarray]] = [{} for _ in loops]
    gains = [np.linalg.pinv(_static_gain(process, law)) for law in loops]

    def stage(i: int, k: int) -> np.ndarray:
        for d in stages[k]:
            if d not in maps[i]:
                maps[i][d] = setpoint_map(process, loops[i], d)
        return _worst_rms(FILTER_POLES, gains[i], np.stack([maps[i][d] for d in stages[k]]), r, trials, cands)

    # the loops not yet computed at every delay, by their bound's smallest (then the grid's order), with
    # their bound and next stage; the candidates computed at every delay in a heap, by (RMS, the grid's
    # index: ties as the stable sort of the whole grid broke them)
    waiting: list[tuple[float, int, int]] = []
    heap: list[tuple[float, int]] = []
    bounds: dict[int, np.ndarray] = {}

    def computed(i: int, k: int, value: np.ndarray) -> None:
        if k + 1 < len(stages):
            bounds[i] = value if k == 0 else np.maximum(bounds[i], value)
            heapq.heappush(waiting, (float(np.min(bounds[i])), i, k + 1))
        else:
            for n, w in enumerate(value.ravel()):
                heapq.heappush(heap, (float(w), i * per + n))

    for i in range(len(loops)):
        computed(i, 0, stage(i, 0))
    while waiting or heap:
        if waiting and (not heap or not heap[0][0] < waiting[0][0] * (1 - BOUND_ROUNDING)):
            _, i, k = heapq.heappop(waiting)
            computed(i, k, stage(i, k))
            continue
        _, n = heapq.heappop(heap)
        i, (a, c) = n // per, divmod(n % per, len(cands))
        gain, lead = cands[c]
        yield loops[i], gain * gains[i], FILTER_POLES[a], lead


def _first_certified(process: Any, ranked: Iterable[Any], judged: int, r: np.ndarray, trials: int, level: float,
                     t0: float) -> RangeDesign:
    """The first of the ranked candidates whose maps contract at every delay and that ``certify`` certifies
    over the range, or :class:`InfeasibleDesignError` with the best failure's numbers."""
    delays, p = process.delays, process.n_outputs
    switching = process.delay_varies == "trial"
    searched, beyond, best_fail = 0, 0, None
    for law in ranked:
        searched += 1
        lifted = _lifted(process, law)
        maps, radii = lifted[3], lifted[4]
        measure, label, fails = radii, "radii", max(radii.values()) >= 1
        if switching and not fails:
            norms = {d: float(np.linalg.norm(M, 2)) for d, M in maps.items()}
            if max(norms.values()) >= 1:
                # one norm does not contract at every delay, but certify also tries each delay's Lyapunov
                # function as a common one and a switched one: a few such candidates go to it (each a
                # certificate that may fail), the rest are judged by the norm
                measure, label, beyond = norms, "norms", beyond + 1
                fails = beyond > PAST_ONE_NORM
        if fails:
            if best_fail is None or max(measure.values()) < max(best_fail[1].values()):
                best_fail = (law, measure, label)
            continue
        law = dataclasses.replace(law, source=f"design_over_delays: delays {delays[0]}..{delays[-1]},"
                                  f" {process.delay_varies}")
        cert = certify(process, law, radius=0.0)
        if not cert.certified:
            if label == "norms" and (best_fail is None or max(measure.values()) < max(best_fail[1].values())):
                best_fail = (law, measure, label)
            continue
        return _result(law, cert, lifted, r, trials, level, p, searched, t0)
    failing = "" if best_fail is None else (f"; the best candidate's {best_fail[2]} " + ", ".join(
        f"{v:.4f} at delay {d}" for d, v in best_fail[1].items() if v >= 1))
    raise InfeasibleDesignError(f"design_over_delays: no candidate of the grid is certified for every delay of"
                                f" {delays[0]}..{delays[-1]} ({judged} judged){failing}", status=Status.INFEASIBLE)
