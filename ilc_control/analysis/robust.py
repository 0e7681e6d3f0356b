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
other: :func:`~ilc_control.certify` raises :class:`~ilc_control.exceptions.CertificateError` if it ever sees both.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import as_positive_float, choice
from ..exceptions import CertificateError, InaccurateSolutionWarning, Status
from ..laws import MODELS, DirectLaw, IndirectLaw, InnerLaw, as_law
from ..laws.causal import learning_loop
from ..lmi.program import Certificate
from ..laws.repetitive import trial_process
from .causal_lmis import _radius, _trial_measure, solve_loop_lmi, solve_trial_lmi
from .delay import DelayVerdict

__all__ = ["RobustCertificate", "destabilising_search"]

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
        ``rho(D)``, ``max_w rho(G(e^jw))`` of the repetitive process (0.0 when ``searched`` is False).
    searched : bool
        Whether the search ran (``certify(..., search=False)``: the LMIs alone).
    destabilising : ndarray or None
        A constant Delta with ``||Delta|| <= radius`` whose measure is ``>= 1``, if one was found.
    certificates : dict
        The numpy re-check of each LMI solved (:class:`ilc_control.lmi.Certificate`).
    elapsed : float
        Seconds.
    witness_sequence : tuple of int or None
        A delay moving within the trial (``delay_varies="sample"``): a per-sample delay sequence of the
        range which, repeated on every trial, makes the learning diverge, if one was found.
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
    searched: bool = True
    witness_sequence: tuple[int, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"certified": self.certified, "radius": self.radius, "model": self.model, "part": self.part,
                "margin": self.margin, "gamma": self.gamma, "inner": self.inner, "trial": self.trial,
                "worst_rho": self.worst_rho if self.searched else None,
                "destabilising": None if self.destabilising is None else self.destabilising.tolist(),
                "elapsed_s": self.elapsed, "law_tau": self.law_tau, "witness_delay": self.witness_delay,
                "witness_sequence": None if self.witness_sequence is None else list(self.witness_sequence),
                "delays": {str(d): v.to_dict() for d, v in self.delays.items()}}

    def __repr__(self) -> str:
        state = "certified" if self.certified else "NOT certified"
        extra = "" if self.destabilising is None else ", destabilising Delta found"
        if self.witness_delay is not None:
            extra += f" at plant delay {self.witness_delay}"
        where = ""
        if self.law_tau is not None and set(self.delays) != {self.law_tau}:
            where = f", law designed for tau={self.law_tau}, plant delays {sorted(self.delays)}"
        found = f"worst rho found {self.worst_rho:.4f}" if self.searched else "no search for a destabilising Delta"
        return (f"RobustCertificate({state}, {self.model} loop, part={self.part!r}, radius={self.radius:g}{where},"
                f" {found}{extra})")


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


def _certify_one(process: Any, law: Any, r: float, model: str, part: str, search: bool, seed: int,
                 t0: float, level: bool = True) -> RobustCertificate:
    """The law on a plant with the law's own delay (or on the paper's delay-free model); ``level`` False
    leaves the H-infinity level out (``gamma`` None)."""
    loop = law.uncertain_loop(process, model, "natural")
    certs: dict[str, Certificate] = {}
    sol = solve_loop_lmi(loop, r)
    inner_ok = sol is not None
    margins = [sol.certificate.margin] if inner_ok else []
    gamma = None
    if inner_ok:
        certs["robust stability"] = sol.certificate
    if inner_ok and level:
        with warnings.catch_warnings():
            # a minimum approached but not attained: the back-off solve still certifies its level
            warnings.simplefilter("ignore", InaccurateSolutionWarning)
            hsol = None
            for form in ("primal", "dual"):       # conditioning decides which one solves
                # the level itself is wanted, not a wide margin: no back-off solve if the minimiser's
                # own point passes the re-check (the stability LMI above supplies the margin)
                hsol = solve_loop_lmi(loop, r, hinf=form, minimise=lambda v, o: v.rho, polish=False)
                if hsol is not None:
                    break
        if hsol is not None:
            certs["H-infinity level"] = hsol.certificate
            gamma = float(np.sqrt(hsol.objective))
    trial_ok = None
    learning = _learning(law, part)
    if learning:
        Xi0, E, H, ns = _trial(process, law, model)
        tsol = solve_trial_lmi(Xi0, E, H, ns, r) if inner_ok else None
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
                               f" measure of {worst:.6f} >= 1: the certificate is wrong", status=Status.CONTRADICTION)
    return RobustCertificate(certified=certified, radius=r, model=model, part=part,
                             margin=min(margins) if certified else None, gamma=gamma if certified else None,
                             inner=inner_ok, trial=trial_ok, worst_rho=worst, destabilising=bad,
                             certificates=certs, elapsed=time.perf_counter() - t0, searched=search)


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
