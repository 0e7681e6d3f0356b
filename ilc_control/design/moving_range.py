"""The range design for a delay moving within the trial (``delay_varies="sample"``): a short search ordered by
what the sector test of :mod:`ilc_control.analysis.moving_delay` is sensitive to.

The certificate along the trial is one norm below 1 for the learnt profile's map under every delay sequence.
On the case study it holds only for a loop detuned well below the range's and a learning gain below the range
law's (``benchmarks/RESULTS.md``), and each test costs tens of factorisations, so the search is ordered by what
the test is most sensitive to rather than by the RMS alone:

* the detuned loops of :func:`~ilc_control.design.delay_range.design_over_delays`' grid that are stable at
  every delay, the least sensitive to the delay's moves first: by the gain ``||H||_2`` of their channel of the
  register's consecutive differences (learning-free; :func:`least_sensitive` builds the channel over the whole
  trial only for the loops a window of it cannot rule out), at most :data:`SAMPLE_LOOPS` of them;
* on each, the filter poles of :data:`SAMPLE_POLES` from the fastest, and for each the largest of the gains
  :data:`SAMPLE_GAINS` whose test holds (:func:`_largest_gain`), each gain with the lead of the lowest
  worst-case RMS after ``trials`` trials at the range's constant delays (the lifted recursion of
  :mod:`.range_rank`); the first pole with a gain that holds is the loop's law;
* then the same loop built for the longer delays of the range, at that pole and gain (:func:`_longer`): the
  least sensitive loop is the one built for the shortest delay, and one built for a longer delay tracks
  better (its predictor leads the plant further) and is more sensitive. On the case study at tau 4, the
  paper's Case 1 loop detuned, built for 3, 4, 5, 6 at the same gain: worst RMS after 30 trials 23.0, 19.4,
  16.2, 13.8 bar, ``||H||_2`` 0.27, 0.30, 0.40, 0.48, the test holding for 3, 4, 5, and for 6 by a hair
  (its value -2e-5). The longest design delay whose test holds is found by bisection, the test taken as
  monotone in it as in the gain;
* of these laws the one of the lowest worst-case RMS, certified by :func:`~ilc_control.certify` (the switched
  robust-stability LMI within the trial, the sector test along it, the sequences drawn checked against its
  bound).

It is a short search, not an optimisation: a faster law may pass the test on a loop not tried.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..analysis.certificates import certify
from ..analysis.delay import setpoint_map
from ..analysis.moving_delay import _holds, moving_delay_channel
from ..exceptions import InfeasibleDesignError, Status
from ..laws import DirectLaw
from ..laws.phases import phase_loops
from .range_parts import RangeDesign, _learning, _lifted, _result, _stable_loops, _static_gain
from .range_rank import _worst_rms

__all__ = ["SAMPLE_POLES", "SAMPLE_GAINS", "SAMPLE_LOOPS", "SAMPLE_WINDOW"]

#: the learning filter's poles tried for a moving delay (the test hardly depends on them, the RMS does)
SAMPLE_POLES = (0.3, 0.5, 0.7, 0.9)
#: the learning gains tried, as fractions of the inverse of the loop's static gain, the largest first
SAMPLE_GAINS = (0.3, 0.2, 0.15, 0.1, 0.075, 0.05, 0.035, 0.025)
#: the loops tried, the smallest channel gains first
SAMPLE_LOOPS = 1
#: the samples of the window whose channel bounds a loop's channel gain from below (:func:`_window_bound`)
SAMPLE_WINDOW = 40
#: a window's bound is read as below a loop's channel gain only after this relative reduction: the two norms
#: are of different matrices, each computed to a few units of the last digit times their size (the window's
#: entries are the channel's own, bit for bit, on the case study)
WINDOW_BOUND_ROUNDING = 1e-9


def design_moving(process: Any, base: Any, trials: int, r: np.ndarray, level: float, t0: float) -> RangeDesign:
    """The range design for ``delay_varies="sample"`` from the loop ``base`` (the module's text): the
    :class:`~ilc_control.RangeDesign` of the law certified, or :class:`InfeasibleDesignError`."""
    delays, p = process.delays, process.n_outputs
    stable = _stable_loops(process, base)
    loops = least_sensitive(process, stable, SAMPLE_LOOPS)
    found, tried, best_fail = [], 0, None
    leads = range(delays[-1] - delays[0] + 2)
    for law in loops:
        for q in SAMPLE_POLES:
            best, n, fail = _largest_gain(process, law, r, trials, q, leads)
            tried += n
            if fail is not None and (best_fail is None or fail[0] < best_fail[0]):
                best_fail = fail
            if best is not None:
                # a slower filter at the gain the test allows leaves more error (on the case study: 12, 14,
                # 18 and 35 % of trial 0's at the poles 0.3 .. 0.9, the same gain passing): the loop stops
                found.append(best[:2])
                more, n = _longer(process, law, stable, best[2], q, r, trials, leads)
                found, tried = found + more, tried + n
                break
    for _, cand in sorted(found, key=lambda x: x[0]):
        cand = dataclasses.replace(cand, source=f"design_over_delays: delays {delays[0]}..{delays[-1]}, sample")
        cert = certify(process, cand, radius=0.0)
        if not cert.certified:
            continue
        return _result(cand, cert, _lifted(process, cand), r, trials, level, p, tried, t0)
    failing = ("" if best_fail is None else f"; the best test's largest eigenvalue {best_fail[0]:.4g} >= 0"
               if np.isfinite(best_fail[0]) else "; the best test's part on the differences is not negative definite")
    raise InfeasibleDesignError(f"design_over_delays: no law of the {len(loops)} loops tried is"
                                f" certified for a delay moving within the trial over {delays[0]}..{delays[-1]}"
                                f" ({tried} sector tests){failing}", status=Status.INFEASIBLE)


def _maps(process: Any, law: Any) -> tuple[np.ndarray, np.ndarray]:
    """A loop's set-point maps at the range's delays (stacked) and the inverse of its static gain: what its
    candidates of :func:`_candidate` share."""
    return (np.stack([setpoint_map(process, law, d) for d in process.delays]),
            np.linalg.pinv(_static_gain(process, law)))


def _candidate(process: Any, law: Any, maps: tuple[np.ndarray, np.ndarray], k: float, q: float, r: np.ndarray,
               trials: int, leads: Any) -> tuple[float, Any]:
    """``law`` learning at ``k`` times the inverse of its static gain through the filter pole ``q``, with the
    lead of the lowest worst-case RMS after ``trials`` trials at the range's constant delays (``maps``, its
    :func:`_maps`): ``(that RMS, the law)``."""
    Gs, K0 = maps
    worst = _worst_rms((q,), K0, Gs, r, trials, [(k, lead) for lead in leads])[0]
    lead = int(np.argmin(worst))
    return float(worst[lead]), _learning(law, k * K0, q, lead)


def _bisect(count: int, judge: Any, longest: bool = False) -> list[tuple[int, Any, Any]]:
    """Bisection over ``count`` candidates whose sector test is taken as monotone along them: for the first that
    holds (those that hold are the last ones), or with ``longest`` for the last that holds (they are the first
    ones). Every candidate judged, in the order judged: ``(index, its test, what judge gave with it)``;
    ``judge(i) = (test, anything)``."""
    lo, hi, judged = 0, count - 1, []
    while lo <= hi:
        i = (lo + hi) // 2
        test, extra = judge(i)
        judged.append((i, test, extra))
        # a test that holds moves the search toward the wanted end, one that fails away from it
        lo, hi = (i + 1, hi) if bool(test.certified) == longest else (lo, i - 1)
    return judged


def _largest_gain(process: Any, law: Any, r: np.ndarray, trials: int, q: float, leads: Any,
                  ) -> tuple[tuple[float, Any, float] | None, int, tuple[float, Any] | None]:
    """On one loop and filter pole, the largest of :data:`SAMPLE_GAINS` whose sector test holds:
    ``((worst RMS, law, gain) or None, tests run, the failing test nearest to holding)``
    (:func:`_candidate`). The test is monotone in the gain on the case study (a slower learning is closer to
    the filter alone), so the ladder (from the largest gain down) is bisected from its middle."""
    maps = _maps(process, law)

    def judge(i: int) -> tuple[Any, tuple[float, Any]]:
        worst, cand = _candidate(process, law, maps, SAMPLE_GAINS[i], q, r, trials, leads)
        return _holds(process, cand), (worst, cand)

    judged = _bisect(len(SAMPLE_GAINS), judge)
    held = [(i, extra) for i, test, extra in judged if test.certified]
    failed = [(test.largest, extra[1]) for _, test, extra in judged if not test.certified]
    best = None
    if held:
        i, (worst, cand) = min(held, key=lambda x: x[0])
        best = (worst, cand, SAMPLE_GAINS[i])
    return best, len(judged), min(failed, key=lambda x: x[0]) if failed else None


def _longer(process: Any, law: Any, stable: list[Any], k: float, q: float, r: np.ndarray, trials: int,
            leads: Any) -> tuple[list[tuple[float, Any]], int]:
    """The loop ``law`` built for the longer delays of the range (among ``stable``), each learning at gain
    ``k`` and pole ``q`` (:func:`_candidate`): those whose test holds, as ``(worst RMS, law)``, and the tests
    run. The longest that holds is bisected for (the module's text)."""
    same = _scaling(law)
    longer = sorted((x for x in stable if x.tau > law.tau and _scaling(x) == same), key=lambda x: x.tau)

    def judge(i: int) -> tuple[Any, tuple[float, Any]]:
        worst, cand = _candidate(process, longer[i], _maps(process, longer[i]), k, q, r, trials, leads)
        return _holds(process, cand), (worst, cand)

    judged = _bisect(len(longer), judge, longest=True)
    return [extra for _, test, extra in judged if test.certified], len(judged)


def _scaling(law: Any) -> bytes:
    """The gains of the loop within the trial (not its design delay): the grid's scaling of the base loop."""
    parts = (law.Ld, law.Kd1) if isinstance(law, DirectLaw) else (law.L, law.K1, law.K2)
    return b"".join(np.ascontiguousarray(x, dtype=float).tobytes() for x in parts)


def least_sensitive(process: Any, laws: list[Any], count: int) -> list[Any]:
    """The ``count`` laws of ``laws`` whose channel of the register's consecutive differences has the
    smallest gain ``||H||_2`` (:func:`~ilc_control.analysis.moving_delay.moving_delay_channel`; learning-free),
    the smallest first, equal gains in the given order. A law's channel over the whole trial (tens of
    milliseconds) is built only while a lower bound of its gain can still place it among them: the gain over a
    window of :data:`SAMPLE_WINDOW` samples within the trial (:func:`_window_bound`), a block of ``H``. The
    result is the full ranking's (on the case study the window rules out 36 of 40 loops at tau 4)."""
    low = [_window_bound(process, law) * (1 - WINDOW_BOUND_ROUNDING) for law in laws]
    exact: dict[int, float] = {}
    for i in sorted(range(len(laws)), key=lambda j: low[j]):
        if len(exact) >= count and low[i] > sorted(exact.values())[count - 1]:
            break                                # this and every later law exceed the count-th gain
        exact[i] = float(np.linalg.norm(moving_delay_channel(process, laws[i])[3], 2))
    return [laws[i] for i in sorted(exact, key=lambda j: (exact[j], j))[:count]]


def _window_bound(process: Any, law: Any) -> float:
    """A lower bound of the channel gain ``||H||_2``: the norm of ``H``'s block over :data:`SAMPLE_WINDOW`
    consecutive samples within the trial (a block's norm is at most the whole's). There the loop is the same
    at every sample, so the block is the block Toeplitz matrix of the channel's Markov parameters
    ``Cw A^(l-1) Bp``, ``l >= 1`` (the channel is strictly causal: its diagonal blocks are 0), built from a
    few powers instead of the trial's recursion."""
    delays = process.delays
    R = max(delays[-1], law.tau)
    within = {d: phase_loops(process, law, d, register=R) for d in delays}
    tau_c = within[delays[0]][3]
    A = within[delays[0]][0].A
    n_state, m = process.B.shape
    nd = len(delays) - 1
    Bp = np.zeros((A.shape[0], m))
    Bp[:n_state] = process.B
    Bp = np.tile(Bp, (1, nd))                    # p(s) = sum_i p_i(s) enters the plant's input
    Cw = np.vstack([within[a][0].Cv - within[b][0].Cv for b, a in zip(delays[:-1], delays[1:])])
    # a trial no longer than the controller's blind samples has no such window: one sample's block (0) bounds it
    W, b = max(min(SAMPLE_WINDOW, process.samples - tau_c), 1), nd * m
    blocks, X = np.zeros((W, b, b)), Bp
    for lag in range(1, W):
        blocks[lag] = Cw @ X
        X = A @ X
    lags = np.subtract.outer(np.arange(W), np.arange(W)).clip(min=0)
    return float(np.linalg.norm(blocks[lags].transpose(0, 2, 1, 3).reshape(W * b, W * b), 2))
