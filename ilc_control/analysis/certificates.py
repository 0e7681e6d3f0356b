"""Certificates for the loop that runs on every plant delay a process states.

:func:`certify` judges the law's own controller, built for the delay the law was designed for
(``law.tau``), on the plant's delay ``process.tau`` or on every delay of ``process.tau_range``. At
the law's own delay the certificate is the one of :mod:`.robust` (robust stability within the
trial, the 2D LMI along it); at any other delay the robust-stability LMI of the loop with both
registers within the trial, and along the trial the exact finite-trial test of :mod:`.delay` (at a
radius, the lifted small-gain test of :mod:`.delay_robust`, else a constant Delta the learning diverges
on, found by the same search as within the trial).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from typing import Any

import numpy as np

from .._blas import blas_threads_limited
from .._progress import long_running
from .._validation import as_seed
from ..exceptions import CertificateError, DesignError, NumericalFailureError, Status
from ..lmi.program import Certificate
from ..laws.causal import natural_loop
from .causal_lmis import _radius, solve_balanced, solve_loop_lmi, switched_stability_lmi
from .delay import (DelayVerdict, _profile_map, between_trials, lifted_contraction, lifted_radius, profile_maps,
                    profile_samples)
from .delay_robust import lifted_small_gain
from .moving_delay import moving_delay_test
from .robust import RobustCertificate, _certify_one, _learning, _measure, _prepare, destabilising_search

__all__ = ["certify"]


@long_running("certify")
def certify(process: Any, gains: Any, *, radius: float | None = None, model: str = "causal", part: str = "all",
            search: bool = True, seed: int = 0, level: bool = True) -> RobustCertificate:
    """Certify a law on the loop that runs (default) or on the paper's delay-free model.

    Parameters
    ----------
    process : BatchProcess
    gains : InnerLaw, IndirectLaw or DirectLaw, or a design result carrying one
    radius : float, optional
        ``||Delta|| <= radius`` (default: the radius a design was made for, else the process's own).
    model : {"causal", "delay_free"}
        The loop with the true delay, observer and predictor (default), or the paper's (11)/(61).
    part : {"all", "inner"}
        ``"inner"`` judges the loop within a trial alone (the inner loop of an indirect law).
    search : bool
        Also search for a destabilising constant Delta.
    level : bool
        Also the H-infinity level ``gamma`` at the law's own delay (default). False leaves it out
        (``gamma`` None) where only the verdict is wanted: its minimisation is the certificate's
        costliest part (a direct law at tau = 11: 8.9 s with it, 0.21 s without).

    Returns
    -------
    RobustCertificate

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=10)
    >>> cert = ilc.certify(proc, ilc.cases.paper_gains(3, "indirect"))
    >>> cert.certified, cert.destabilising is not None, cert.worst_rho > 1
    (False, True, True)
    """
    t0 = time.perf_counter()
    law, r = _prepare(process, gains, radius, model, part)
    seed = as_seed("seed", seed)
    for name, flag in (("search", search), ("level", level)):
        if not isinstance(flag, bool):
            raise TypeError(f"{name}: expected True or False, got {flag!r}")
    if model == "delay_free":
        return _certify_one(process, law, r, model, part, search, seed, t0, level)
    tau_c = law.design_tau(process)
    filtered = getattr(law, "filtered", False)      # no 2D form: along the trial the lifted map
    if process.delays == (tau_c,) and not filtered:
        cert = _certify_one(process, law, r, model, part, search, seed, t0, level)
        return dataclasses.replace(cert, law_tau=tau_c, delays={tau_c: _own_verdict(process, law, part, cert, tau_c)})
    return _certify_delays(process, law.with_tau(tau_c), r, part, search, seed, t0, level)


_PD_HINT = (" (the PD law integrates the error into profile samples a delay does not reach; a learning filter"
            " bounds them: design_over_delays)")


def _between_trials(process: Any, law: Any, r: float, verdicts: dict[int, DelayVerdict]) -> None:
    """A delay that changes between trials, each delay certified for itself: the verdicts of the delays
    where no quadratic function common to all decreases are replaced (not certified, with the reason)."""
    # each delay is certified for itself; a delay that switches between trials needs a quadratic function of
    # the learnt profile that decreases at every delay's map (the PD law's error has no recursion of its own
    # when the plant changes between trials): nominally one norm, a common Lyapunov function or a switched
    # one (analysis.delay.between_trials); at a radius for every Delta(t) too, the small-gain test with
    # P = I on that profile
    pd = not getattr(law, "filtered", False)
    if r == 0:
        ok, how = between_trials(process, law)
        for d in process.delays:
            verdicts[d] = (dataclasses.replace(verdicts[d], how=f"{verdicts[d].how}; between trials: {how}") if ok else
                           dataclasses.replace(verdicts[d], certified=False, trial=False,
                                               reason="a delay changing from trial to trial: " + how + _PD_HINT * pd))
        return
    maps = profile_maps(process, law)
    for d in process.delays:
        nrm = float(np.linalg.norm(maps[d], 2))
        ok, why = nrm < 1, (f"a delay changing from trial to trial: the map of the learnt profile has norm"
                            f" {nrm:.4f} >= 1 at delay {d}, no common norm" + _PD_HINT * pd)
        if ok and pd:
            # the filtered law's delays were judged on its profile with P = I already
            ok = lifted_small_gain(process, law, d, r, switching=True).certified
            why = (f"a delay changing from trial to trial at radius {r:g}: the lifted small-gain test with one"
                   f" norm of the learnt profile for every delay fails at delay {d}")
        if not ok:
            verdicts[d] = dataclasses.replace(verdicts[d], certified=False, trial=False, reason=why)


def _own_verdict(process: Any, law: Any, part: str, cert: RobustCertificate, delay: int) -> DelayVerdict:
    """The verdict at the law's own delay; its ``rho`` at least the nominal plant's measure, which a
    certificate without the search for a destabilising Delta does not compute (the other delays' verdicts
    always have it: a delay's rho is never 0 for "not looked at")."""
    v = _verdict_of(cert, delay)
    if cert.searched:
        return v
    q = law.uncertain_loop(process, "causal", "natural").D0.shape[1]
    return dataclasses.replace(v, rho=float(_measure(process, law, "causal", _learning(law, part))(np.zeros((q, q)))))


def _verdict_of(cert: RobustCertificate, delay: int) -> DelayVerdict:
    return DelayVerdict(delay=delay, certified=cert.certified, inner=cert.inner, trial=cert.trial,
                        how="robust stability LMI; 2D LMI along the trial" if cert.trial is not None
                        else "robust stability LMI", rho=cert.worst_rho, witness=cert.destabilising)


def _certify_delays(process: Any, law: Any, r: float, part: str, search: bool, seed: int,
                    t0: float, level: bool = True) -> RobustCertificate:
    """Every plant delay of ``process.delays`` under the law's own controller (see :mod:`.delay`)."""
    tau_c = law.tau
    varies = process.delay_varies
    if varies == "sample" and len(process.delays) > 1:
        return _certify_switching(process, law, r, part, search, seed, t0)
    verdicts: dict[int, DelayVerdict] = {}
    certs: dict[str, Certificate] = {}
    margins: list[float] = []
    gammas: list[float | None] = []
    # a delay changing between trials needs one norm for every delay: at a radius, P = I alone
    switching = varies == "trial" and len(process.delays) > 1
    weights = ("identity",) if switching else ("identity", "lyapunov")
    for d in process.delays:
        proc_d = dataclasses.replace(process, tau=d, tau_range=None, delay_varies="constant")
        if d == tau_c and not getattr(law, "filtered", False):
            c = _certify_one(proc_d, law, r, "causal", part, search, seed, t0, level)
            verdicts[d] = _own_verdict(proc_d, law, part, c, d)
            certs.update({f"{k} (delay {d})": v for k, v in c.certificates.items()})
            if c.certified and c.margin is not None:
                margins.append(c.margin)
            gammas.append(c.gamma)
        else:
            v, vc, margin = _mismatched(proc_d, law, r, part, search, seed, weights)
            verdicts[d] = v
            certs.update({f"{k} (delay {d})": x for k, x in vc.items()})
            if margin is not None:
                margins.append(margin)
            gammas.append(None)
    learning = _learning(law, part)
    if switching and learning and all(v.certified for v in verdicts.values()):
        _between_trials(process, law, r, verdicts)
    certified = all(v.certified for v in verdicts.values())
    witness = next(((d, v) for d, v in sorted(verdicts.items(), key=lambda kv: abs(kv[0] - tau_c))
                    if v.witness is not None), None)
    trials = [v.trial for v in verdicts.values()]
    return RobustCertificate(
        certified=certified, radius=r, model="causal", part=part,
        margin=min(margins) if certified and margins else None,
        gamma=(max(g for g in gammas if g is not None) if certified and all(g is not None for g in gammas)
               else None),
        inner=all(v.inner for v in verdicts.values()),
        trial=None if all(t is None for t in trials) else all(bool(t) for t in trials),
        worst_rho=max(v.rho for v in verdicts.values()),
        destabilising=None if witness is None else witness[1].witness, certificates=certs,
        elapsed=time.perf_counter() - t0, law_tau=tau_c, delays=verdicts,
        witness_delay=None if witness is None else witness[0], searched=search)


def _mismatched(process: Any, law: Any, r: float, part: str, search: bool, seed: int,
                weights: tuple[str, ...] = ("identity", "lyapunov")) -> tuple[DelayVerdict, dict[str, Certificate],
                                                                           float | None]:
    """A plant delay (``process.tau``) that is not the law's, or a law with a learning filter: within the
    trial the robust-stability LMI of the loop that runs; along the trial the lifted map at ``Delta = 0``
    (see :mod:`.delay`) and, at a radius, the lifted small-gain test (:mod:`.delay_robust`) with the
    weights ``weights``."""
    d = process.tau
    loop = law.uncertain_loop(process, "causal", "natural")
    certs: dict[str, Certificate] = {}
    sol = solve_loop_lmi(loop, r)
    inner_ok = sol is not None
    if inner_ok:
        certs["robust stability"] = sol.certificate
    learning = _learning(law, part)
    rho_in, bad_in = _radius(loop.A), None
    if rho_in >= 1:
        bad_in = np.zeros((loop.D0.shape[1],) * 2)      # the nominal plant itself
    elif search:
        rho_in, Delta = destabilising_search(lambda D: _radius(loop.A_at(D)), loop.D0.shape[1], r, seed=seed)
        bad_in = Delta if rho_in >= 1 else None
    if inner_ok and bad_in is not None:
        raise CertificateError(f"certify: the LMI certifies the loop within a trial at plant delay {d}, radius {r:g},"
                               f" but Delta = {bad_in.tolist()} gives a spectral radius of {rho_in:.6f} >= 1: the"
                               " certificate is wrong", status=Status.CONTRADICTION)
    rho_lift, confirmed = lifted_contraction(process, law, d) if learning else (0.0, None)
    worst = max(rho_in, rho_lift)
    q = loop.D0.shape[1]
    bad = bad_in if bad_in is not None else (np.zeros((q, q)) if rho_lift >= 1 else None)
    trial_ok: bool | None = None
    reason, how = "", "robust stability LMI"
    if learning:
        how += "; lifted map along the trial (Delta = 0)"
        if rho_lift >= 1:
            trial_ok = False
        elif confirmed is None:         # a radius below 1 no quadratic function confirms: rounding, no certificate
            trial_ok, reason = False, (f"along the trial the lifted map's spectral radius is computed as {rho_lift:.4f}"
                                       " < 1, but neither P = I nor its own Lyapunov function confirms it in double"
                                       " precision (its eigenvalues are ill-conditioned)")
        elif r > 0 and not inner_ok:
            trial_ok = False            # along the trial a loop not certified within it certifies nothing
        elif r > 0:
            # Delta(t) repeated on every trial: the lifted small-gain test (one norm for every delay when
            # the delay changes from trial to trial), else a constant Delta the learning diverges on
            test = lifted_small_gain(process, law, d, r, weights=weights)
            how = ("robust stability LMI; lifted small-gain test along the trial (Delta(t) repeated on every"
                   f" trial, P = {test.weight}, margin {test.margin:.3g})" if test.certified else how)
            trial_ok = test.certified
            if not test.certified and search and bad is None:
                with blas_threads_limited(1):        # many 201 x 201 eigenproblems (see delay_robust)
                    rho_t, D_t = destabilising_search(lambda D: lifted_radius(process, law, d, D), q, r, seed=seed)
                worst = max(worst, rho_t)
                if rho_t >= 1:
                    bad = D_t
            if not test.certified and bad is None:
                reason = (f"along the trial the lifted map converges for the nominal plant (rho = {rho_lift:.4f}),"
                          f" but the lifted small-gain test fails at radius {r:g} and "
                          + ("no constant Delta the learning diverges on was found" if search else
                             "no search for a constant Delta the learning diverges on was asked for"))
        else:
            trial_ok, how = True, how + f", confirmed by {confirmed}"
    if not inner_ok and bad is None:
        reason = reason or "the robust-stability LMI has no solution and no destabilising Delta was found"
    certified = bool(inner_ok and trial_ok is not False)
    margin = sol.certificate.margin if certified and sol is not None else None
    return (DelayVerdict(delay=d, certified=certified, inner=inner_ok, trial=trial_ok, how=how, rho=worst,
                         witness=bad, reason=reason), certs, margin)


def _certify_switching(process: Any, law: Any, r: float, part: str, search: bool, seed: int,
                       t0: float) -> RobustCertificate:
    """A delay that may change at every sample within the range: the loops of every delay on one register
    of ``max(tau_max, tau_c)`` commands, certified within the trial by one Lyapunov function common to
    all (:func:`~.causal_lmis.switched_stability_lmi`). A witness is a periodic delay sequence (up to
    three samples long) whose loop over one period has a spectral radius ``>= 1``. Along the trial no
    certificate is built for a delay that moves within the trial: a learning law is then not certified,
    with that reason, whatever the verdict within the trial."""
    delays = process.delays
    R = max(delays[-1], law.tau)
    ctrl = law.controller(process)
    loops = {d: natural_loop(process, ctrl, delay=d, register=R) for d in delays}
    broke = False
    try:
        # one Lyapunov matrix for every delay's loop, on one state space: one change of coordinates for all
        sol = solve_balanced(lambda ls: switched_stability_lmi(ls, r), list(loops.values()), shared=True)
    except NumericalFailureError:
        sol, broke = None, True
    except DesignError:
        sol = None
    inner_ok = sol is not None
    worst, seq = 0.0, None
    for n in (1, 2, 3):                         # every delay sequence of period n, at Delta = 0
        for word in itertools.product(delays, repeat=n):
            M = np.eye(loops[delays[0]].A.shape[0])
            for d in word:
                M = loops[d].A @ M
            rho = _radius(M) ** (1.0 / n)
            if rho > worst * (1 + 1e-9):          # the shortest sequence of a given radius
                worst, seq = rho, word
    bad = seq if worst >= 1 else None
    if inner_ok and bad is not None:
        raise CertificateError(f"certify: the switched LMI certifies every delay sequence in {delays[0]}..{delays[-1]}"
                               f" but the periodic sequence {list(bad)} has a spectral radius {worst:.6f} >= 1: the"
                               " certificate is wrong", status=Status.CONTRADICTION)
    learning = _learning(law, part)
    certs = {"switched robust stability": sol.certificate} if inner_ok else {}
    sequence, reason, along, how = None, "", None, "switched robust-stability LMI (common Lyapunov function)"
    if learning and inner_ok:
        along, sequence, reason, how = _along_moving(process, law, r, seed, how)
    elif not inner_ok:
        reason = (("the solver broke down on the switched robust-stability LMI (in balanced and Lyapunov"
                   " coordinates too): not certified, which is not a proof that no certificate exists" if broke else
                   "the switched robust-stability LMI has no solution")
                  + ", and no periodic delay sequence up to three samples long destabilises the loop within the trial")
    if bad is not None:
        reason = f"the periodic delay sequence {list(bad)} destabilises the loop within the trial (rho {worst:.4f})"
    trial_ok = bool(along) if learning else None
    certified = bool(inner_ok and trial_ok is not False)
    verdicts = {d: DelayVerdict(delay=d, certified=certified, inner=inner_ok, trial=trial_ok, how=how, rho=worst,
                                witness=np.zeros((loops[d].D0.shape[1],) * 2) if bad is not None and d in bad
                                else None, reason=reason) for d in delays}
    return RobustCertificate(
        certified=certified, radius=r, model="causal", part=part,
        margin=sol.certificate.margin if certified and sol is not None else None, gamma=None, inner=inner_ok,
        trial=trial_ok, worst_rho=worst,
        destabilising=None if bad is None else np.zeros((loops[delays[0]].D0.shape[1],) * 2), certificates=certs,
        elapsed=time.perf_counter() - t0, law_tau=law.tau, delays=verdicts,
        witness_delay=None if bad is None else int(bad[0]), searched=search, witness_sequence=sequence)


def _along_moving(process: Any, law: Any, r: float, seed: int,
                  how: str) -> tuple[bool, tuple[int, ...] | None, str, str]:
    """Along the trial under a delay moving within it: ``(certified, witness sequence, reason, how)``. The
    sequences drawn first (a witness ends it); then the sector test of :mod:`.moving_delay` (one norm for
    every sequence, and at a radius every ``Delta(t)`` of it), which the sequences' maps (nominal) check:
    one above its bound is a contradiction."""
    hint = "; certify with part='inner' for the loop within the trial"
    sequence, reason, norm = _sequences_along(process, law, seed)
    if sequence is not None:
        return False, sequence, reason, how
    if norm >= 1:
        # a sequence's map of norm 1 or more: no bound below 1 holds for every sequence, the test cannot
        return False, None, reason + hint, how
    test = moving_delay_test(process, law, radius=r)
    if not test.certified:
        value = (f"largest eigenvalue {test.largest:.4g} >= 0" if np.isfinite(test.largest) else
                 "no multiplier tried makes its part on the differences negative definite")
        return False, None, reason + (f"; the sector test on the register's consecutive differences does not hold"
                                      f" ({value}){hint}"), how
    assert test.bound is not None
    if norm > test.bound * (1 + SEQUENCE_BOUND_TOL):
        raise CertificateError(f"certify: the sector test bounds the learnt profile's map by {test.bound:.6f} for"
                               f" every delay sequence of the range, but a sequence drawn has norm {norm:.6f}:"
                               " the certificate is wrong", status=Status.CONTRADICTION)
    within = f" and every Delta(t) of radius {r:g}" if r > 0 else ""
    return True, None, "", (how + f"; along the trial the sector test on the register's consecutive differences:"
                            f" ||M||_2 <= {test.bound_text} for every delay sequence{within}")


#: the per-sample delay sequences drawn to judge the learning under a delay moving within the trial
SEQUENCE_DRAWS = 8
#: a sequence drawn whose map's norm exceeds the sector test's bound by more than this (relative) contradicts
#: it: the norm of a 201 x 201 map is computed to about 1e-15, the bound to the test's tolerance
SEQUENCE_BOUND_TOL = 1e-6


def _sequences_along(process: Any, law: Any, seed: int) -> tuple[tuple[int, ...] | None, str, float]:
    """What random sequences of the range show along the trial, ``(witness, reason, largest norm)``: one
    repeated on every trial whose map has a spectral radius ``>= 1`` is a witness (the learning diverges on
    it); else the reason says how far they converge and whether one trial's map of the learnt profile has a
    norm ``>= 1`` (then no norm common to every sequence contracts: a delay moving differently in each
    trial is not covered by one)."""
    rng = np.random.default_rng(seed)
    rho = norm = 0.0
    R = None if getattr(law, "filtered", False) else profile_samples(process, law)
    for _ in range(SEQUENCE_DRAWS):
        seq = rng.choice(np.asarray(process.delays), size=process.samples)
        r_s = lifted_radius(process, law, seq)
        if r_s >= 1:
            return tuple(int(d) for d in seq), (f"a per-sample delay sequence of the range, drawn (witness_sequence),"
                                                f" repeated on every trial makes the learning diverge: its map's"
                                                f" spectral radius is {r_s:.4f} >= 1"), np.inf
        rho, norm = max(rho, r_s), max(norm, float(np.linalg.norm(_profile_map(process, law, seq, R), 2)))
    tail = (f", but one trial's map of the learnt profile has norm {norm:.3f} >= 1: no norm common to every"
            " sequence contracts, so a delay moving differently in each trial is not covered by one" if norm >= 1
            else f", and every map contracts (norm at most {norm:.3f}): a hint, not a certificate")
    return None, (f"the learning along the trial is not certified for a delay that moves within a trial: of"
                  f" {SEQUENCE_DRAWS} sequences drawn, each repeated on every trial converges (spectral radius"
                  f" at most {rho:.3f}){tail}"), norm
