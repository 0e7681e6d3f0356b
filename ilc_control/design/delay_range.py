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
  lowest worst-case RMS after ``trials`` trials (the lifted recursion from rest), then certified by
  :func:`~ilc_control.analysis.certificates.certify` (the robust-stability LMI within the trial at
  every delay, the lifted map along it).

This is a search over a few structured parameters, each candidate checked exactly; it is not an
LMI synthesis over the delay vertices (the output-feedback problem with a common Lyapunov function is
bilinear). The design is for the nominal plant (``Delta = 0``); ``certify`` at a radius judges the law
it returns with the lifted small-gain test along the trial (:mod:`ilc_control.analysis.delay_robust`).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._progress import long_running
from .._blas import blas_threads_limited
from .._validation import as_int
from ..analysis.certificates import certify
from ..analysis.delay import update_matrix, filter_matrix, setpoint_map
from ..analysis.moving_delay import _holds, least_sensitive
from ..analysis.robust import RobustCertificate
from ..exceptions import InfeasibleDesignError, Status
from ..laws import DirectLaw, IndirectLaw, InnerLaw, as_law
from ..laws.causal import natural_loop
from .range_rank import _worst_rms

__all__ = ["design_over_delays", "RangeDesign", "SCALES", "OBSERVER_SCALES", "FILTER_POLES", "GAINS", "SAMPLE_POLES",
           "SAMPLE_GAINS", "SAMPLE_LOOPS"]

#: the inner loop's feedback (K1, K2) scaled by these, the largest first
SCALES = (1.0, 0.5, 0.3, 0.2, 0.1)
#: the observer gain scaled by these
OBSERVER_SCALES = (1.0, 0.5)
#: the learning filter's poles tried; none is not among them: without a filter the PD law's lifted map on a
#: plant of a longer delay than the law's has every eigenvalue 1, and one of a shorter delay (measured on
#: the case study over 3..6) a radius above 1 for every gain of a grid
FILTER_POLES = (0.3, 0.5, 0.7)
#: a delay changing between trials: the candidates whose maps contract but not in one norm that go to
#: certify (its common and switched Lyapunov functions) before the norm alone judges the rest
PAST_ONE_NORM = 4
#: K3 as these fractions of the inverse of the inner loop's static gain
GAINS = (0.3, 0.6, 0.9)
#: the learning filter's poles tried for a moving delay (the test hardly depends on them, the RMS does)
SAMPLE_POLES = (0.3, 0.5, 0.7, 0.9)
#: the learning gains tried, as fractions of the inverse of the loop's static gain, the largest first
SAMPLE_GAINS = (0.3, 0.2, 0.15, 0.1, 0.075, 0.05, 0.035, 0.025)
#: the loops tried, the smallest channel gains first
SAMPLE_LOOPS = 1


@dataclass(frozen=True)
class RangeDesign:
    """A law certified over a delay range, and what the robustness costs at each delay.

    ``law``: the law, of the structure of the one detuned (its ``tau``, ``filter_pole``, ``error_lead``
    chosen); ``certificate``:
    :func:`~ilc_control.certify` of it over the range; ``delays``: per delay ``rho`` and ``norm`` of the
    lifted map of the profile, ``rms`` after each of ``trials`` trials from rest (the lifted recursion,
    nominal plant, no disturbance), ``converged_rms`` (the error the filter leaves), ``trials_to_1pct``
    (the first trial below 1 % of the reference's peak; None if never in 200 trials); ``searched``: the
    candidates judged; ``floor``: what any learnt profile of this loop can do when each trial's delay is
    unknown until it runs (RMS (57), as ``rms``): ``"least_squares"`` the error at each delay of the one
    profile fitting every delay of the range at once (least squares), and ``"any_profile_at_least"`` its
    mean square over the delays, below which no profile's goes. A law learns towards the delay of the last
    trial, so under a delay drawn anew each trial it stays above this floor.
    """

    law: IndirectLaw | DirectLaw
    certificate: RobustCertificate
    delays: dict[int, dict[str, Any]]
    trials: int
    searched: int
    elapsed: float = field(default=0.0, compare=False)
    floor: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"law": self.law.to_dict(), "certified": self.certificate.certified, "trials": self.trials,
                "searched": self.searched, "elapsed": self.elapsed,
                "floor": {"any_profile_at_least": self.floor.get("any_profile_at_least"),
                          "least_squares": {str(d): v for d, v in self.floor.get("least_squares", {}).items()}},
                "delays": {str(d): {k: (list(v) if isinstance(v, np.ndarray) else v) for k, v in row.items()}
                           for d, row in self.delays.items()}}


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
        test of :mod:`ilc_control.analysis.moving_delay`; a shorter search on slower laws: for each filter
        pole of ``SAMPLE_POLES`` the largest of ``SAMPLE_GAINS`` the test allows, on the ``SAMPLE_LOOPS``
        detuned loops least sensitive to the delay's moves).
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
        return _design_moving(process, base, trials, r, level, t0)
    # (worst RMS, the law's parts): a law is built only for the candidates the certification reaches
    ranked: list[tuple[float, tuple[Any, np.ndarray, float, int]]] = []
    for trial_law in _stable_loops(process, base):
        Gs = np.stack([setpoint_map(process, trial_law, d) for d in delays])
        K0 = np.linalg.pinv(_static_gain(process, trial_law))
        cands = list(itertools.product(GAINS, range(delays[-1] - delays[0] + 2)))
        worst = _worst_rms(FILTER_POLES, K0, Gs, r, trials, cands)
        for q, w_q in zip(FILTER_POLES, worst):
            ranked += [(float(w), (trial_law, k * K0, q, lead)) for w, (k, lead) in zip(w_q, cands)]
    ranked.sort(key=lambda x: x[0])          # stable: equal RMS keep the grid's order
    return _first_certified(process, (_learning(*parts) for _, parts in ranked), len(ranked), r, trials, level, t0)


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
        measure, label, judged = radii, "radii", max(radii.values()) >= 1
        if switching and not judged:
            norms = {d: float(np.linalg.norm(M, 2)) for d, M in maps.items()}
            if max(norms.values()) >= 1:
                # one norm does not contract at every delay, but certify also tries each delay's Lyapunov
                # function as a common one and a switched one: a few such candidates go to it (each a
                # certificate that may fail), the rest are judged by the norm
                measure, label, beyond = norms, "norms", beyond + 1
                judged = beyond > PAST_ONE_NORM
        if judged:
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


def _lifted(process: Any, law: Any) -> tuple[dict[int, np.ndarray], np.ndarray, np.ndarray, dict[int, np.ndarray],
                                               dict[int, float]]:
    """``(G_d, Lambda, Q, M_d, rho_d)``: the law's set-point maps, update, filter, and the learnt profile's map
    ``Q (I - Lambda G_d)`` and its spectral radius at every delay of the range."""
    T, p = process.samples, process.n_outputs
    Gd = {d: setpoint_map(process, law, d) for d in process.delays}
    Lam, Q = update_matrix(law, T, p), filter_matrix(law, T, p)
    maps = {d: Q @ (np.eye(T * p) - Lam @ G) for d, G in Gd.items()}
    return Gd, Lam, Q, maps, {d: float(np.max(np.abs(np.linalg.eigvals(M)))) for d, M in maps.items()}


def _result(law: Any, cert: Any, lifted: Any, r: np.ndarray, trials: int, level: float, p: int, searched: int,
            t0: float) -> RangeDesign:
    """The :class:`RangeDesign` of a certified law from its :func:`_lifted` maps."""
    Gd, Lam, Q, maps, radii = lifted
    rows = {d: _costs(maps[d], radii[d], Q, Lam, G, r, trials, level, p) for d, G in Gd.items()}
    return RangeDesign(law=law, certificate=cert, delays=rows, trials=trials, searched=searched,
                       elapsed=time.perf_counter() - t0, floor=_profile_floor(Gd, r, p))


def _detuned(base: Any, a: float, b: float, tau_c: int) -> Any:
    """The law of ``base``'s structure with its feedback scaled by ``a``, its observer by ``b``, built for
    ``tau_c``, its learning gain the identity (set by :func:`_learning`)."""
    if isinstance(base, DirectLaw):
        m, p = base.Kd2.shape
        return DirectLaw(Ld=b * base.Ld, Kd1=a * base.Kd1, Kd2=np.eye(m, p), Kd3=np.zeros((m, p)), tau=tau_c)
    p = base.K1.shape[0]
    return IndirectLaw(L=b * base.L, K1=a * base.K1, K2=a * base.K2, K3=np.eye(p), K4=np.zeros((p, p)), tau=tau_c)


def _stable_loops(process: Any, base: Any) -> list[Any]:
    """The grid's detuned loops stable within the trial at every delay of the range, in the grid's order."""
    delays, grid = process.delays, list(itertools.product(SCALES, OBSERVER_SCALES, process.delays))
    laws = (_detuned(base, a, b, t) for a, b, t in grid)
    loops = [law for law in laws if all(_inner_stable(process, law, d) for d in delays)]
    if not loops:
        scales = f"feedback x {SCALES[0]:g}..{SCALES[-1]:g}, observer x {OBSERVER_SCALES[0]:g}..{OBSERVER_SCALES[-1]:g}"
        raise InfeasibleDesignError(f"design_over_delays: none of the {len(grid)} detuned loops of the grid ({scales})"
                                    f" is stable within the trial at every delay of {delays[0]}..{delays[-1]}, so no"
                                    " learning covers the range: a narrower tau_range, or another loop (inner=)",
                                    status=Status.INFEASIBLE)
    return loops


def _learning(law: Any, K: np.ndarray, q: float, lead: int) -> Any:
    """``law`` learning by ``v <- Q (v + K e(t + lead))``: the proportional gain, no derivative."""
    gain = {"Kd2": K} if isinstance(law, DirectLaw) else {"K3": K}
    return dataclasses.replace(law, **gain, filter_pole=q, error_lead=lead)


def _inner_stable(process: Any, law: Any, d: int) -> bool:
    loop = natural_loop(process, law.controller(process), delay=d)
    return bool(np.max(np.abs(np.linalg.eigvals(loop.A_at(0.0)))) < 1)


def _static_gain(process: Any, law: Any) -> np.ndarray:
    """The inner loop's static gain from the set-point to the output (the same at every delay)."""
    loop = natural_loop(process, law.controller(process), delay=law.tau)
    n = loop.A.shape[0]
    return loop.C @ np.linalg.solve(np.eye(n) - loop.A, loop.Bw)


def _profile_floor(Gd: dict[int, np.ndarray], r: np.ndarray, p: int) -> dict[str, Any]:
    """:attr:`RangeDesign.floor`: the least-squares profile of the stacked ``G_d v = r`` over the samples
    (57) counts, its RMS at each delay, and their mean square (the residual: no profile has less)."""
    A = np.vstack([G[p:] for G in Gd.values()])
    v = np.linalg.lstsq(A, np.tile(r[p:], len(Gd)), rcond=None)[0]
    per = {d: _rms57(r - G @ v, p) for d, G in Gd.items()}
    return {"any_profile_at_least": float(np.sqrt(np.mean(np.square(list(per.values()))))), "least_squares": per}


def _rms57(e: np.ndarray, p: int) -> float:
    """(57) of one stacked error: ``sqrt(1/alpha sum_{t=1}^{alpha} |e(t)|^2)``."""
    return float(np.sqrt(np.sum(e[p:] ** 2) / (e.size // p - 1)))


def _rms_after(Q: np.ndarray, Lam: np.ndarray, G: np.ndarray, r: np.ndarray, trials: int, p: int) -> list[float]:
    """The RMS of trials ``0..trials`` from rest: ``v_k+1 = Q (v_k + Lambda (r - G v_k))``."""
    v, out = np.zeros(G.shape[1]), []
    for _ in range(trials + 1):
        e = r - G @ v
        out.append(_rms57(e, p))
        if not np.isfinite(out[-1]) or out[-1] > 1e12:
            out += [np.inf] * (trials + 1 - len(out))
            break
        v = Q @ (v + Lam @ e)
    return out


def _costs(M: np.ndarray, rho: float, Q: np.ndarray, Lam: np.ndarray, G: np.ndarray, r: np.ndarray, trials: int,
           level: float, p: int) -> dict[str, Any]:
    n = M.shape[0]
    v_inf = np.linalg.solve(np.eye(n) - M, Q @ Lam @ r)
    rms = _rms_after(Q, Lam, G, r, max(trials, 200), p)
    hit = next((k for k, x in enumerate(rms) if x <= level), None)
    return {"rho": rho, "norm": float(np.linalg.norm(M, 2)),
            "rms": rms[:trials + 1], "converged_rms": _rms57(r - G @ v_inf, p),
            "trials_to_1pct": hit}


def _design_moving(process: Any, base: Any, trials: int, r: np.ndarray, level: float, t0: float) -> RangeDesign:
    """The range design for ``delay_varies="sample"``, from the loop ``base``.

    The certificate along the trial is the sector test of :mod:`ilc_control.analysis.moving_delay`: one norm
    below 1 for the learnt profile's map under every delay sequence. On the case study it holds only for a
    loop detuned well below the range's and a learning gain below the range law's (``benchmarks/RESULTS.md``),
    and each test costs tens of factorisations, so the search is ordered by what the test is most sensitive
    to rather than by the RMS alone:

    * the detuned loops of the grid above that are stable at every delay, the
      least sensitive to the delay's moves first: by the gain ``||H||_2`` of their channel of the register's
      consecutive differences (learning-free), at most :data:`SAMPLE_LOOPS` of them;
    * on each, the filter poles of :data:`SAMPLE_POLES` from the fastest, and for each the largest of the
      gains :data:`SAMPLE_GAINS` whose test holds (:func:`_largest_gain`), each gain with the lead of the
      lowest worst-case RMS after ``trials`` trials at the range's constant delays (the lifted recursion of
      :mod:`.range_rank`); the first pole with a gain that holds is the loop's law;
    * of these laws the one of the lowest worst-case RMS, certified by :func:`~ilc_control.certify`
      (the switched robust-stability LMI within the trial, the sector test along it, the sequences drawn
      checked against its bound).

    It is a short search, not an optimisation: a faster law may pass the test on a loop not tried.
    """
    delays, p = process.delays, process.n_outputs
    loops = least_sensitive(process, _stable_loops(process, base), SAMPLE_LOOPS)
    found, tried, best_fail = [], 0, None
    leads = range(delays[-1] - delays[0] + 2)
    for law in loops:
        Gs = np.stack([setpoint_map(process, law, d) for d in delays])
        K0 = np.linalg.pinv(_static_gain(process, law))
        for q in SAMPLE_POLES:
            best, n, fail = _largest_gain(process, law, K0, Gs, r, trials, q, leads)
            tried += n
            if fail is not None and (best_fail is None or fail[0] < best_fail[0]):
                best_fail = fail
            if best is not None:
                # a slower filter at the gain the test allows leaves more error (on the case study: 12, 14,
                # 18 and 35 % of trial 0's at the poles 0.3 .. 0.9, the same gain passing): the loop stops
                found.append(best)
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


def _largest_gain(process: Any, law: Any, K0: np.ndarray, Gs: np.ndarray, r: np.ndarray, trials: int, q: float,
                  leads: Any) -> tuple[tuple[float, Any] | None, int, tuple[float, Any] | None]:
    """On one loop and filter pole, the largest of :data:`SAMPLE_GAINS` whose sector test holds, each gain with
    the lead of the lowest worst-case RMS after ``trials`` trials: ``(its (worst RMS, law) or None, tests
    run, the failing test nearest to holding)``. The test is monotone in the gain on the case study (a
    slower learning is closer to the filter alone), so the ladder is bisected from its middle."""
    lo, hi, best, fail, tried = 0, len(SAMPLE_GAINS) - 1, None, None, 0      # SAMPLE_GAINS from the largest down
    while lo <= hi:
        i = (lo + hi) // 2
        k = SAMPLE_GAINS[i]
        worst = _worst_rms((q,), K0, Gs, r, trials, [(k, lead) for lead in leads])[0]
        lead = int(np.argmin(worst))
        cand = _learning(law, k * K0, q, lead)
        tried += 1
        test = _holds(process, cand)
        if test.certified:
            best, hi = (float(worst[lead]), cand), i - 1         # try a larger gain
        else:
            lo = i + 1
            if fail is None or test.largest < fail[0]:
                fail = (test.largest, cand)
    return best, tried, fail

