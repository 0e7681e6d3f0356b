"""A delay known only to a range: the law's loop on a plant whose delay is not the law's.

A law carries the delay it was designed for (``law.tau``, or the process's nominal one for
gains designed on a delay-free model); the plant may have any delay of ``process.tau_range``.
For a plant delay ``d`` other than the law's ``tau_c`` the loop that runs is
:func:`~ilc_control.laws.causal.natural_loop` with a register of ``max(d, tau_c)`` commands:
the plant reads ``u(t - d)``, the controller's observer and predictor the commands it issued
``tau_c`` samples ago. Within the trial that loop is certified by the same robust-stability LMI
as at the law's own delay. Along the trial it has no repetitive-process form at plant time (the
set-point reaches the plant ``tau_c - d`` samples early or late), so the certificate there is the
exact finite-trial one: the lifted trial-to-trial error map ``e_k+1 = (I - G_d Lambda) e_k`` over
the ``alpha + 1`` samples, ``G_d`` the set-point-to-output map of the loop that runs (built
here from the loop's matrices, with the controller blind before ``t = 0`` and silent once its
commands would reach a plant of its own delay after the trial, as the runtime is),
``Lambda`` the PD update. For a delay constant over the trials the error converges iff
``rho(I - G_d Lambda) < 1``, which certifies once a quadratic function confirms it
(:func:`confirmed_radius`: the computed radius of these non-normal maps is ill-conditioned); for a
delay that changes from trial to trial a common norm, ``||I - G_d Lambda||_2 < 1`` for every ``d``
(``V(e) = |e|^2`` decreases whatever the sequence), is sufficient. Both are for the nominal plant
(``Delta = 0``); with a norm-bounded ``Delta`` the certificate along the trial is the lifted small-gain
test of :mod:`.delay_robust`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..laws import DirectLaw, IndirectLaw
from ..laws.phases import phase_loops, setpoint_map

#: a quadratic function confirms a lifted map's contraction when its test matrix, scaled, has its largest
#: eigenvalue below minus this (room for the rounding of a 201 x 201 symmetric eigenproblem, about 1e-13)
CONTRACTION_TOL = 1e-9

__all__ = ["lifted_error_map", "learning_map", "filter_matrix", "update_matrix", "lifted_radius",
           "lifted_contraction", "confirmed_radius", "reachable_norm",
           "profile_samples", "profile_maps", "between_trials",
           "setpoint_map", "phase_loops", "DelayVerdict"]


def update_matrix(law: Any, T: int, p: int) -> np.ndarray:
    """``Lambda``: ``v_k+1(j) = v_k(j) + K e_k(j + l) + K4 e_k(j + l + 1)`` (``l`` the law's learning lead,
    0 for the paper's (23) and (60); the direct law's ``K, K4`` are ``Kd, Kd3``), both indices held at the
    last sample ``alpha`` (where the derivative vanishes: ``e_k(alpha + 1)`` does not exist), for the
    stacked ``(T p)`` error."""
    if isinstance(law, IndirectLaw):
        K, K4 = law.K, law.K4
    else:
        K, K4 = law.Kd, law.Kd3
    lead = law.error_lead
    nv = K.shape[0]
    Lam = np.zeros((T * nv, T * p))
    for j in range(T):
        a, b = min(j + lead, T - 1), min(j + lead + 1, T - 1)
        Lam[j * nv:(j + 1) * nv, a * p:(a + 1) * p] += K
        Lam[j * nv:(j + 1) * nv, b * p:(b + 1) * p] += K4
    return Lam


def filter_matrix(law: Any, T: int, p: int) -> np.ndarray:
    """``Q = F^T F`` of the law's learning filter over the stacked ``(T p)`` profile: ``F`` the first-order
    low-pass ``z(t) = q z(t - 1) + (1 - q) v(t)`` from rest, each channel alone (the identity without a
    filter). ``||Q||_2 < 1`` for any pole in (0, 1): ``|F(e^jw)| <= 1``."""
    q = float(getattr(law, "filter_pole", 0.0))
    if q == 0.0:
        return np.eye(T * p)
    h = (1.0 - q) * q ** np.arange(T)
    F = np.zeros((T, T))
    for j in range(T):
        F[j:, j] = h[:T - j]
    return np.kron(F.T @ F, np.eye(p))


def lifted_error_map(process: Any, law: Any, delay: int | None = None, Delta: Any = 0.0) -> np.ndarray:
    """The trial-to-trial error map ``e_k+1 = M e_k`` over one trial, ``M = I - G_d Lambda``, of a
    learning law on a plant of delay ``delay`` (default the process's nominal one) at a constant
    ``Delta`` (exact: the repetitive disturbance cancels from trial to trial).

    Examples
    --------
    >>> import numpy as np, ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> law = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    >>> M = ilc.analysis.lifted_error_map(proc, law, 5)
    >>> M.shape, bool(M[0, 0] == 1)          # y(0) of a plant at rest: no profile reaches it
    ((201, 201), True)
    """
    G, Lam = _lifted_parts(process, law, delay, Delta)
    if getattr(law, "filtered", False):
        raise ValueError("lifted_error_map: a law with a learning filter has no error recursion of its own"
                         " (e_k+1 depends on the profile, not on e_k alone); use learning_map, the map of the"
                         " learnt profile")
    return np.eye(G.shape[0]) - G @ Lam


def learning_map(process: Any, law: Any, delay: int | None = None, Delta: Any = 0.0) -> np.ndarray:
    """The trial-to-trial map of the learnt profile, ``v_k+1 = M v_k + Q Lambda (r - c_d)``,
    ``M = Q (I - Lambda G_d)``, over one trial on a plant of delay ``delay`` at a constant ``Delta``
    (``Q`` the law's learning filter, the identity for the paper's law). Constant delay: the profile,
    and with it the error, converges iff ``rho(M) < 1``; ``||M||_2 < 1`` for every delay of a range:
    it contracts whatever the delay of each trial.

    Examples
    --------
    >>> import dataclasses, ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> law = dataclasses.replace(ilc.cases.paper_gains(1, "indirect").with_tau(4), filter_pole=0.5)
    >>> ilc.analysis.learning_map(proc, law, 4).shape
    (201, 201)
    """
    G, Lam = _lifted_parts(process, law, delay, Delta)
    Q = filter_matrix(law, process.samples, Lam.shape[0] // process.samples)
    return Q @ (np.eye(Lam.shape[0]) - Lam @ G)


def lifted_radius(process: Any, law: Any, delay: int | None = None, Delta: Any = 0.0) -> float:
    """The spectral radius of the lifted error map on the samples the learning can reach.

    An output sample that no learnt profile reaches (``y(0)`` of a plant at rest, and more on a plant
    of a longer delay than the law's) keeps its error from trial to trial: an eigenvalue 1 of the full
    map that says nothing about convergence. On the others the error obeys
    ``e_S,k+1 = (I - G_S Lambda_SS) e_S,k + const``, and converges iff this radius is below 1.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> law = ilc.cases.paper_gains(1, "indirect").with_tau(4)
    >>> [ilc.analysis.lifted_radius(proc, law, d) < 1 for d in (4, 5)]
    [True, False]
    """
    M = _reachable_map(process, law, delay, Delta)
    return float(np.max(np.abs(np.linalg.eigvals(M)))) if M.size else 1.0


def reachable_norm(process: Any, law: Any, delay: int | None = None) -> float:
    """The norm a delay that changes from trial to trial needs below 1 at every delay of
    ``process.delays``: the map of the learnt profile from one trial to the next on the plant of delay
    ``delay``. For the paper's PD law, ``||I - Lambda_R G_d,R||_2`` on the profile samples ``R`` that reach
    an output at some delay of the range (:func:`profile_samples`): its error has no recursion of its own
    when the delay changes (``e_k+1`` depends on the profile, not on ``e_k`` alone), and a sample of ``R``
    that this delay does not reach is a unit vector of the map, so the norm is at least 1 there (the update
    integrates the error into a sample the next trial of another delay feels). For a law with a learning
    filter: ``||Q (I - Lambda G_d)||_2`` of the whole profile (:func:`learning_map`). Below 1 at every delay,
    ``|v - v_d|`` contracts towards each trial's fixed point whatever the sequence: the profile and the
    error stay bounded, and converge once the delay stops changing."""
    M = _profile_map(process, law, delay)
    return float(np.linalg.norm(M, 2)) if M.size else 1.0


def _profile_map(process: Any, law: Any, delay: Any, R: np.ndarray | None = None) -> np.ndarray:
    """The map of the learnt profile from one trial to the next on the plant of delay ``delay`` (an int or one
    per sample): a filtered law's whole profile (:func:`learning_map`); the PD law's on the samples ``R``
    (default :func:`profile_samples`, computed once by a caller that loops over delays)."""
    if getattr(law, "filtered", False):
        return learning_map(process, law, delay)
    G, Lam = _lifted_parts(process, law, delay, 0.0)
    R = profile_samples(process, law) if R is None else R
    return np.eye(R.size) - Lam[R] @ G[:, R]


def profile_maps(process: Any, law: Any) -> dict[int, np.ndarray]:
    """The map of the learnt profile from one trial to the next at every delay of ``process.delays``, on the
    state :func:`reachable_norm` judges (a law with a learning filter: its whole profile; the PD law: the
    profile samples some delay of the range reaches)."""
    R = None if getattr(law, "filtered", False) else profile_samples(process, law)
    return {d: _profile_map(process, law, d, R) for d in process.delays}


def between_trials(process: Any, law: Any, tol: float = CONTRACTION_TOL) -> tuple[bool, str]:
    """A delay that changes from trial to trial over ``process.delays``: ``(certified, how)``, by a quadratic
    function of the learnt profile that decreases at every delay's map (:func:`profile_maps`), whatever the
    sequence: tried in turn, one norm (``P = I``: every ``||M_d||_2 < 1``), the Lyapunov function of one
    delay's map common to all (``M_e' P M_e - P = -I``, then ``M_d' P M_d < P`` for every ``d``), and the
    switched one of Daafouz, Riedinger and Iung (IEEE TAC 47(11), 2002: ``P_d`` each delay's own,
    ``M_d' P_e M_d < P_d`` for every pair). Each condition is the largest eigenvalue of the matrix scaled by
    its ``P`` below ``-tol``, confirmed by a Cholesky factorisation; ``how`` names the function that
    holds, or what failed."""
    from scipy.linalg import solve_discrete_lyapunov

    maps = profile_maps(process, law)
    norms = {d: float(np.linalg.norm(M, 2)) for d, M in maps.items()}
    if max(norms.values()) < 1:
        return True, "one norm of the learnt profile (P = I) for every delay"
    stable = all(np.max(np.abs(np.linalg.eigvals(M))) < 1 for M in maps.values())
    own = {d: solve_discrete_lyapunov(M.T, np.eye(M.shape[0])) for d, M in maps.items()} if stable else {}

    def decreases(M: np.ndarray, P_from: np.ndarray, P_to: np.ndarray) -> bool:
        return _decreases(M, P_from, P_to, tol)

    for e, P in own.items():
        if all(decreases(M, P, P) for M in maps.values()):
            return True, f"one quadratic Lyapunov function of the learnt profile for every delay (delay {e}'s)"
    if own and all(decreases(maps[d], own[d], own[e]) for d in maps for e in maps):
        return True, "a switched quadratic Lyapunov function of the learnt profile (each delay's own)"
    d = max(norms, key=lambda k: norms[k])
    return False, (f"no quadratic function of the learnt profile tried decreases at every delay: the norm is"
                   f" {norms[d]:.4f} >= 1 at delay {d}, and neither a delay's own Lyapunov function nor the"
                   " switched one holds" + ("" if stable else " (a delay's map is not stable)"))


def _decreases(M: np.ndarray, P_from: np.ndarray, P_to: np.ndarray, tol: float) -> bool:
    """``M' P_to M - P_from``, scaled by ``P_from``'s largest eigenvalue, has its largest eigenvalue below
    ``-tol``, confirmed by a Cholesky factorisation of its negative."""
    N = M.T @ P_to @ M - P_from
    N = (N + N.T) / (2 * np.max(np.linalg.eigvalsh((P_from + P_from.T) / 2)))
    if np.max(np.linalg.eigvalsh(N)) >= -tol:
        return False
    try:
        np.linalg.cholesky(-N)
    except np.linalg.LinAlgError:
        return False
    return True


def lifted_contraction(process: Any, law: Any, delay: int | None = None,
                       tol: float = CONTRACTION_TOL) -> tuple[float, str | None]:
    """:func:`lifted_radius` at ``Delta = 0``, and when it is below 1 the quadratic function that confirms
    it: ``"P = I"`` (``||M||_2 < 1``), ``"its Lyapunov function"`` (``M' P M - P = -I`` solved, then
    ``M' P M < P`` checked as :func:`between_trials` checks), or None.

    The computed spectral radius alone is not a certificate: these maps are far from normal, and their
    eigenvalues move by much more than the rounding (on the case study's range laws a perturbation of
    1e-15 relative moved the radius by up to 1e-3; the PD law's maps at a shorter delay than its own
    move from 2.4 to 5e9). A quadratic Lyapunov function, checked by a symmetric eigenproblem and a
    Cholesky factorisation, is: its test moves by no more than the rounding. None means the radius
    computed below 1 could not be confirmed in double precision."""
    M = _reachable_map(process, law, delay)
    return confirmed_radius(M, tol) if M.size else (1.0, None)


def confirmed_radius(M: np.ndarray, tol: float = CONTRACTION_TOL) -> tuple[float, str | None]:
    """``(rho, how)`` of one square map: its computed spectral radius, and below 1 the quadratic function
    that confirms it (see :func:`lifted_contraction`)."""
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    if rho >= 1:
        return rho, None
    if float(np.linalg.norm(M, 2)) < 1 - tol:
        return rho, "P = I"
    from scipy.linalg import solve_discrete_lyapunov
    try:
        P = solve_discrete_lyapunov(M.T, np.eye(M.shape[0]))
    except (np.linalg.LinAlgError, ValueError):
        return rho, None
    if not np.all(np.isfinite(P)):
        return rho, None
    return rho, ("its Lyapunov function" if _decreases(M, P, P, tol) else None)


def profile_samples(process: Any, law: Any) -> np.ndarray:
    """The stacked samples of the learnt profile that reach an output at some delay of ``process.delays``
    (the others never act on an output: the PD law's state under a delay that changes between trials)."""
    reached = None
    for d in process.delays:
        cols = np.any(setpoint_map(process, law, d) != 0, axis=0)
        reached = cols if reached is None else reached | cols
    assert reached is not None
    return np.flatnonzero(reached)


def _reachable_map(process: Any, law: Any, delay: int | None, Delta: Any = 0.0) -> np.ndarray:
    """``I - G_S Lambda_SS``: the lifted map on the output samples some learnt profile reaches (for a law
    with a learning filter the whole profile map: the filter mixes the samples)."""
    if getattr(law, "filtered", False):
        return learning_map(process, law, delay, Delta)
    G, Lam = _lifted_parts(process, law, delay, Delta)
    reach = np.flatnonzero(np.any(G != 0, axis=1))
    return np.eye(reach.size) - G[reach] @ Lam[:, reach]


def _lifted_parts(process: Any, law: Any, delay: int | None, Delta: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(G_d, Lambda)`` of a learning law on a plant of delay ``delay`` (default the process's)."""
    if not isinstance(law, (IndirectLaw, DirectLaw)):
        raise TypeError(f"law: expected an IndirectLaw or DirectLaw, got {type(law).__name__}")
    law.check(process)
    d = process.tau if delay is None else delay
    return setpoint_map(process, law, d, Delta), update_matrix(law, process.samples, process.n_outputs)


@dataclass(frozen=True)
class DelayVerdict:
    """One plant delay's verdict: ``certified`` within and (for a learning law) along the trial.

    ``inner``: the robust-stability LMI of the loop within a trial; ``trial``: along the trial
    (None for an inner law or ``part="inner"``); ``how``: which certificate; ``rho``: the largest
    stability measure seen (spectral radius within the trial, and of the lifted map); ``witness``:
    a Delta (``0`` for the nominal plant) whose measure is ``>= 1``, if one was found; ``reason``
    where neither a certificate nor a witness could be had.
    """

    delay: int
    certified: bool
    inner: bool
    trial: bool | None
    how: str
    rho: float
    witness: np.ndarray | None = None
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"delay": self.delay, "certified": self.certified, "inner": self.inner, "trial": self.trial,
                "how": self.how, "rho": self.rho, "reason": self.reason,
                "witness": None if self.witness is None else np.asarray(self.witness).tolist()}
