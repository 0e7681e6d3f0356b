"""Certificates for the loop that runs: robust stability, the H-infinity level d -> y and stability
along the trial of the causal loop with the true delay, for every ``Delta`` with ``||Delta|| <= radius``
(a full ``q x q`` matrix, time-varying).

Three LMIs, each solved by :mod:`ilc_control.lmi` and re-checked in numpy:

* robust (quadratic) stability of the loop within a trial (:func:`~ilc_control.laws.causal.natural_loop`):
  ``P > 0``, ``eps > 0`` with ``[[-P + eps r^2 F'F, 0, A'P], [0, -eps I, D0'P], [PA, PD0, -P]] < 0``
  (the S-procedure, lossless for one full block);
* the H-infinity level d -> y of that loop, the same with the disturbance and the output added
  (the bounded real lemma);
* for the learning laws, stability along the trial of the repetitive process (28) of the loop at
  plant time (:func:`~ilc_control.laws.causal.plant_time_loop`): ``Xi(Delta) = Xi0 + E Delta H``, a
  block-diagonal ``S = diag(S_state, S_pass)`` (ERRATA A5) and the S-procedure.

Beside the LMIs, a search for a constant destabilising ``Delta`` on the ball (the paper's vertices
``+-r I``, random directions, then a local climb of the spectral radius) gives the worst spectral
radius found. A certificate and a destabilising ``Delta`` at the same radius would contradict each
other: :func:`certify` raises :class:`~ilc_control.exceptions.CertificateError` if it ever sees both.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import as_positive_float, as_seed, choice
from ..exceptions import CertificateError, InaccurateSolutionWarning
from ..laws import MODELS, DirectLaw, IndirectLaw, InnerLaw, as_law
from ..laws.causal import learning_loop
from ..lmi.program import Certificate
from ..laws.repetitive import trial_process
from .causal_lmis import _radius, _solve, _trial_measure, robust_stability_lmi, trial_lmi
from .delay import DelayVerdict, lifted_radius, reachable_norm

__all__ = ["RobustCertificate", "certify", "destabilising_search"]

PARTS = ("all", "inner")
#: the largest radius certify accepts
MAX_RADIUS = 1e6


@dataclass(frozen=True)
class RobustCertificate:
    """What :func:`certify` found for one law, one radius and one model of the loop.

    Attributes
    ----------
    certified : bool
        Every LMI asked for holds (re-checked in numpy) over the whole ball ``||Delta|| <= radius``,
        time-varying Delta included.
    radius, model, part : float, str, str
        What was certified: ``model="causal"`` is the loop that runs, with the true delay.
    margin : float or None
        The smallest strict margin of the LMIs (their largest eigenvalue is below ``-margin / 2``).
    gamma : float or None
        The certified H-infinity level from d to y of the loop within a trial (None if not certified).
    inner, trial : bool or None
        The inner-loop (robust stability) and along-the-trial certificates separately (trial is
        None for ``part="inner"`` or an inner law).
    worst_rho : float
        The largest stability measure found by the search over constant Delta: the spectral radius
        of the loop within a trial, or for the learning laws the largest of that and of
        ``rho(D)``, ``max_w rho(G(e^jw))`` of the repetitive process.
    destabilising : ndarray or None
        A constant Delta with ``||Delta|| <= radius`` whose measure is ``>= 1``, if one was found.
    certificates : dict
        The numpy re-check of each LMI solved (:class:`ilc_control.lmi.Certificate`).
    elapsed : float
        Seconds.
    """

    certified: bool
    radius: float
    model: str
    part: str
    margin: float | None
    gamma: float | None
    inner: bool
    trial: bool | None
    worst_rho: float
    destabilising: np.ndarray | None
    certificates: dict[str, Certificate] = field(default_factory=dict)
    elapsed: float = 0.0
    law_tau: int | None = None
    delays: dict[int, DelayVerdict] = field(default_factory=dict)
    witness_delay: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"certified": self.certified, "radius": self.radius, "model": self.model, "part": self.part,
                "margin": self.margin, "gamma": self.gamma, "inner": self.inner, "trial": self.trial,
                "worst_rho": self.worst_rho,
                "destabilising": None if self.destabilising is None else self.destabilising.tolist(),
                "elapsed_s": self.elapsed, "law_tau": self.law_tau, "witness_delay": self.witness_delay,
                "delays": {str(d): v.to_dict() for d, v in self.delays.items()}}

    def __repr__(self) -> str:
        state = "certified" if self.certified else "NOT certified"
        extra = "" if self.destabilising is None else ", destabilising Delta found"
        if self.witness_delay is not None:
            extra += f" at plant delay {self.witness_delay}"
        where = ""
        if self.law_tau is not None and set(self.delays) != {self.law_tau}:
            where = f", law designed for tau={self.law_tau}, plant delays {sorted(self.delays)}"
        return (f"RobustCertificate({state}, {self.model} loop, part={self.part!r}, radius={self.radius:g}{where},"
                f" worst rho found {self.worst_rho:.4f}{extra})")


# -- the search for a destabilising Delta -----------------------------------------------------

def destabilising_search(measure: Any, q: int, radius: float, *, seed: int = 0, starts: int = 48,
                         climbs: int = 3, steps: int = 40) -> tuple[float, np.ndarray]:
    """Maximise ``measure(Delta)`` over constant ``q x q`` Delta with ``||Delta|| <= radius``.

    The paper's vertices ``+-r I``, random directions and rank-one matrices on the sphere, then a
    projected random climb from the best few. Returns the best value and its Delta.
    """
    rng = np.random.default_rng(seed)
    if radius == 0:
        Z = np.zeros((q, q))
        return measure(Z), Z

    def project(M):
        nrm = np.linalg.norm(M, 2)
        return M if nrm <= radius else M * (radius / nrm)

    cands = [radius * np.eye(q), -radius * np.eye(q)]
    for i in range(starts):
        M = rng.normal(size=(q, q)) if i % 2 else np.outer(rng.normal(size=q), rng.normal(size=q))
        cands.append(radius * M / np.linalg.norm(M, 2))
    scored = sorted(((measure(M), i) for i, M in enumerate(cands)), reverse=True)
    best_val, best = scored[0][0], cands[scored[0][1]]
    for val, i in scored[:climbs]:
        cur, cur_val, step = cands[i], val, 0.3 * radius
        for _ in range(steps):
            trial = project(cur + step * rng.normal(size=(q, q)))
            tv = measure(trial)
            if tv > cur_val:
                cur, cur_val = trial, tv
            else:
                step *= 0.85
        if cur_val > best_val:
            best_val, best = cur_val, cur
    return float(best_val), best


# -- the public functions ---------------------------------------------------------------------

def _prepare(process: Any, gains: Any, radius: float | None, model: str, part: str) -> tuple[Any, float]:
    choice("model", model, MODELS)
    choice("part", part, PARTS)
    law = as_law(gains, (InnerLaw, DirectLaw)).check(process)
    if radius is None:      # a design's own radius, else the process's
        radius = getattr(gains, "radius", None) if gains is not law else None
    r = process.radius if radius is None else as_positive_float("radius", radius, allow_zero=True)
    if r > MAX_RADIUS:
        # r^2 multiplies the LMIs' data: past this their entries span more than double precision
        # resolves (radius=1e308 ended in a LinAlgError inside the solver)
        raise ValueError(f"radius: expected at most {MAX_RADIUS:g} (the LMIs carry r^2), got {r!r}")
    if r > 0 and process.uncertainty is None:
        raise ValueError("radius: this process has no uncertainty description (D, Fa, Fb)")
    return law, r


def _trial(process: Any, law: Any, model: str) -> tuple:
    """``(Xi0, E, H, n_state)`` of the law's repetitive process, the loop at plant time."""
    return trial_process(learning_loop(law, process, model), *law.learning_gains)


def _learning(law: Any, part: str) -> bool:
    return part == "all" and isinstance(law, (IndirectLaw, DirectLaw))


def certify(process: Any, gains: Any, *, radius: float | None = None, model: str = "causal", part: str = "all",
            search: bool = True, seed: int = 0) -> RobustCertificate:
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
    if not isinstance(search, bool):
        raise TypeError(f"search: expected True or False, got {search!r}")
    if model == "delay_free":
        return _certify_one(process, law, r, model, part, search, seed, t0)
    tau_c = law.design_tau(process)
    if process.delays == (tau_c,) and law.tau in (None, process.tau):
        cert = _certify_one(process, law, r, model, part, search, seed, t0)
        return dataclasses.replace(cert, law_tau=tau_c, delays={tau_c: _verdict_of(cert, tau_c)})
    return _certify_delays(process, law.with_tau(tau_c), r, part, search, seed, t0)


def _verdict_of(cert: RobustCertificate, delay: int) -> DelayVerdict:
    return DelayVerdict(delay=delay, certified=cert.certified, inner=cert.inner, trial=cert.trial,
                        how="robust stability LMI; 2D LMI along the trial" if cert.trial is not None
                        else "robust stability LMI", rho=cert.worst_rho, witness=cert.destabilising)


def _certify_delays(process: Any, law: Any, r: float, part: str, search: bool, seed: int,
                    t0: float) -> RobustCertificate:
    """Every plant delay of ``process.delays`` under the law's own controller (see :mod:`.delay`)."""
    tau_c = law.tau
    varies = process.delay_varies
    if varies == "sample" and len(process.delays) > 1:
        raise NotImplementedError(
            "certify: a delay that changes within a trial (delay_varies='sample') needs a common Lyapunov function"
            " of the switched loop on the register-augmented state, which is not built yet; certify with"
            " delay_varies='constant' or 'trial' (each delay constant within a trial)")
    verdicts: dict[int, DelayVerdict] = {}
    certs: dict[str, Certificate] = {}
    margins: list[float] = []
    gammas: list[float | None] = []
    for d in process.delays:
        proc_d = dataclasses.replace(process, tau=d, tau_range=None, delay_varies="constant")
        if d == tau_c:
            c = _certify_one(proc_d, law, r, "causal", part, search, seed, t0)
            verdicts[d] = _verdict_of(c, d)
            certs.update({f"{k} (delay {d})": v for k, v in c.certificates.items()})
            if c.certified and c.margin is not None:
                margins.append(c.margin)
            gammas.append(c.gamma)
        else:
            v, vc, margin = _mismatched(proc_d, law, r, part, search, seed)
            verdicts[d] = v
            certs.update({f"{k} (delay {d})": x for k, x in vc.items()})
            if margin is not None:
                margins.append(margin)
            gammas.append(None)
    learning = _learning(law, part)
    if varies == "trial" and learning and len(process.delays) > 1 and all(v.certified for v in verdicts.values()):
        # each delay is certified for itself; a delay that switches between trials needs one
        # norm that every delay's lifted map contracts (|e|^2 decreases whatever the sequence)
        norms = {d: reachable_norm(dataclasses.replace(process, tau=d, tau_range=None, delay_varies="constant"),
                                    law, d) for d in process.delays}
        for d, nrm in norms.items():
            if r > 0 or nrm >= 1:
                verdicts[d] = dataclasses.replace(
                    verdicts[d], certified=False, trial=False,
                    reason=("a delay changing from trial to trial at radius > 0: no common certificate along"
                            " the trial is built" if r > 0 else
                            f"||I - G_d Lambda||_2 = {nrm:.4f} >= 1: no common norm for switching delays"))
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
        witness_delay=None if witness is None else witness[0])


def _mismatched(process: Any, law: Any, r: float, part: str, search: bool,
                seed: int) -> tuple[DelayVerdict, dict[str, Certificate], float | None]:
    """A plant delay (``process.tau``) that is not the law's: within the trial the robust-stability LMI
    of the loop that runs; along the trial the lifted map at ``Delta = 0`` (see :mod:`.delay`)."""
    d = process.tau
    loop = law.uncertain_loop(process, "causal", "natural")
    certs: dict[str, Certificate] = {}
    sol = _solve(robust_stability_lmi(loop, r))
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
                               " certificate is wrong", status="contradiction")
    rho_lift = lifted_radius(process, law, d) if learning else 0.0
    worst = max(rho_in, rho_lift)
    bad = bad_in if bad_in is not None else (np.zeros((loop.D0.shape[1],) * 2) if rho_lift >= 1 else None)
    trial_ok: bool | None = None
    reason = ""
    how = "robust stability LMI"
    if learning:
        how += "; lifted map along the trial (Delta = 0)"
        if rho_lift >= 1:
            trial_ok = False
        elif r > 0:
            trial_ok = False
            reason = (f"along the trial the lifted map converges for the nominal plant (rho = {rho_lift:.4f}), but no"
                      " certificate along the trial is built for a delay error together with Delta")
        else:
            trial_ok = True
    if not inner_ok and bad is None:
        reason = reason or "the robust-stability LMI has no solution and no destabilising Delta was found"
    certified = bool(inner_ok and trial_ok is not False)
    margin = sol.certificate.margin if certified and sol is not None else None
    return (DelayVerdict(delay=d, certified=certified, inner=inner_ok, trial=trial_ok, how=how, rho=worst,
                         witness=bad, reason=reason), certs, margin)


def _certify_one(process: Any, law: Any, r: float, model: str, part: str, search: bool, seed: int,
                 t0: float) -> RobustCertificate:
    """The law on a plant with the law's own delay (or on the paper's delay-free model)."""
    loop = law.uncertain_loop(process, model, "natural")
    certs: dict[str, Certificate] = {}
    sol = _solve(robust_stability_lmi(loop, r))
    inner_ok = sol is not None
    margins = [sol.certificate.margin] if inner_ok else []
    gamma = None
    if inner_ok:
        certs["robust stability"] = sol.certificate
        with warnings.catch_warnings():
            # a minimum approached but not attained: the back-off solve still certifies its level
            warnings.simplefilter("ignore", InaccurateSolutionWarning)
            hsol = None
            for form in ("primal", "dual"):       # conditioning decides which one solves
                # the level itself is wanted, not a wide margin: no back-off solve if the minimiser's
                # own point passes the re-check (the stability LMI above supplies the margin)
                hsol = _solve(robust_stability_lmi(loop, r, hinf=form), minimise=lambda v, o: v.rho, polish=False)
                if hsol is not None:
                    break
        if hsol is not None:
            certs["H-infinity level"] = hsol.certificate
            gamma = float(np.sqrt(hsol.objective))
    trial_ok = None
    learning = _learning(law, part)
    if learning:
        Xi0, E, H, ns = _trial(process, law, model)
        tsol = _solve(trial_lmi(Xi0, E, H, ns, r)) if inner_ok else None
        trial_ok = tsol is not None
        if tsol is not None:
            certs["stability along the trial"] = tsol.certificate
            margins.append(tsol.certificate.margin)
    worst, bad = 0.0, None
    if search:
        worst, Delta = destabilising_search(_measure(process, law, model, learning), loop.D0.shape[1], r, seed=seed)
        bad = Delta if worst >= 1 else None
    certified = bool(inner_ok and trial_ok is not False)
    if certified and bad is not None:
        raise CertificateError(f"certify: the LMIs certify radius {r:g} but Delta = {bad.tolist()} gives a stability"
                               f" measure of {worst:.6f} >= 1: the certificate is wrong", status="contradiction")
    return RobustCertificate(certified=certified, radius=r, model=model, part=part,
                             margin=min(margins) if certified else None, gamma=gamma if certified else None,
                             inner=inner_ok, trial=trial_ok, worst_rho=worst, destabilising=bad,
                             certificates=certs, elapsed=time.perf_counter() - t0)


def _measure(process: Any, law: Any, model: str, learning: bool, frequencies: int = 256) -> Any:
    """The stability measure of a constant Delta: >= 1 means the loop that runs is not stable."""
    loop = law.uncertain_loop(process, model, "natural")
    if not learning:
        return lambda Delta: _radius(loop.A_at(Delta))
    Xi0, E, H, ns = _trial(process, law, model)

    def measure(Delta):
        inner = _radius(loop.A_at(Delta))
        return inner if inner >= 1 else max(inner, _trial_measure(Xi0 + E @ Delta @ H, ns, frequencies))

    return measure
