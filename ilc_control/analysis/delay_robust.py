"""Along the trial with a delay error *and* the norm-bounded uncertainty: a lifted small-gain certificate.

:mod:`.delay` certifies the learning of a law on a plant whose delay is not the law's (or of a law with a
learning filter, which has no repetitive-process form) by the exact trial-to-trial map over one trial,
for the nominal plant. With ``Delta(t)`` in the ball, repeated on every trial (the model the paper's
trial-difference equation needs), the map of one trial is still linear, and it is a linear fractional
transformation of the stacked uncertainty ``Delta^ = diag(Delta(s))``:

    x_k+1 = M0 x_k + U p,   q = V x_k + H p,   p = Delta^ q,

``x`` the learnt profile (a law with a learning filter) or the reachable error samples (the paper's PD
law), ``M0`` the nominal map of :mod:`.delay`, and ``U, V, H`` the loop's uncertainty channels lifted over
the trial (``H`` strictly lower block-triangular: the loop is causal, so ``I - H Delta^`` is always
invertible). If for a fixed ``P > 0`` and some ``lambda > 0``

    [M0' P M0 - P + r^2 lambda V'V,   M0' P U + r^2 lambda V'H    ]
    [          *                   ,   U' P U + r^2 lambda H'H - lambda I]  < 0,

then ``x' P x`` decreases from trial to trial for every ``Delta(t)`` with ``||Delta(t)|| <= r`` (the
S-procedure on ``|p(s)| <= r |q(s)|``, summed over the samples): the map's spectral radius is below 1 for
every such sequence, and the learning converges. ``P`` is tried as the identity (a common norm, which
also covers a delay that changes from trial to trial) and as the nominal map's Lyapunov matrix
(``M0' P M0 - P = -I``); ``lambda`` by a one-dimensional search (the matrix is affine in ``lambda``, its
largest eigenvalue convex): a grid in ``log lambda``, then refined. No SDP is solved, so nothing needs a
solver's re-check: the verdict is the largest eigenvalue itself, confirmed by a Cholesky factorisation
of the negated matrix. The test is
sufficient, not necessary (one multiplier for all samples, ``P`` fixed); where it fails the
certificates search for a destabilising constant ``Delta`` along the trial.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy.linalg import eigh, solve_discrete_lyapunov
from scipy.optimize import minimize_scalar

from .._blas import blas_threads_limited
from .._validation import as_int, as_positive_float
from .delay import _lifted_parts, filter_matrix, phase_loops, profile_samples

__all__ = ["LiftedUncertainty", "lifted_uncertainty", "lifted_small_gain", "uncertain_profile", "SmallGainVerdict",
           "SMALL_GAIN_TOL"]

#: the largest eigenvalue of the normalised test matrix must be below minus this (a strict inequality
#: with room for the rounding of a 400 x 400 symmetric eigenproblem, about 1e-13 here)
SMALL_GAIN_TOL = 1e-9


class LiftedUncertainty(NamedTuple):
    """The loop of one trial with its uncertainty channel lifted: ``y^ = G0 v^ + Hyp p^``,
    ``q^ = Hqv v^ + Hqp p^``, ``p(s) = Delta(s) q(s)`` for the samples ``s = -tau_c .. alpha`` (the
    commands issued before the trial included), ``nq`` the size of one ``Delta``."""

    G0: np.ndarray
    Hyp: np.ndarray
    Hqv: np.ndarray
    Hqp: np.ndarray
    nq: int

    def at(self, deltas: np.ndarray) -> np.ndarray:
        """The set-point-to-output map at the sequence ``deltas`` (``(samples, nq, nq)``, one per sample)."""
        D = _block_diagonal(deltas)
        return self.G0 + self.Hyp @ D @ np.linalg.solve(np.eye(D.shape[0]) - self.Hqp @ D, self.Hqv)


def _block_diagonal(deltas: np.ndarray) -> np.ndarray:
    S, q, _ = deltas.shape
    D = np.zeros((S * q, S * q))
    for s in range(S):
        D[s * q:(s + 1) * q, s * q:(s + 1) * q] = deltas[s]
    return D


def lifted_uncertainty(process: Any, law: Any, delay: int) -> LiftedUncertainty:
    """The lifted uncertainty channels of ``law``'s loop on a plant of delay ``delay`` over one trial,
    with the same phases as :func:`~ilc_control.laws.phases.setpoint_map` (blind before ``t = 0``,
    silent where its commands would reach a plant of its own delay after the trial)."""
    loop, early, late, tau_c = phase_loops(process, law, delay)
    T, p, nv, nq = process.samples, process.n_outputs, loop.Bw.shape[1], loop.D0.shape[1]
    S = T + tau_c                               # the samples s = -tau_c .. T - 1
    cols = T * nv + S * nq                      # the impulses: v(j), then p(s)
    Z = np.zeros((loop.A.shape[0], cols))
    Y, Q = np.zeros((T * p, cols)), np.zeros((S * nq, cols))
    for i, s in enumerate(range(-tau_c, T)):
        ph = early if s < 0 else late if s >= T - tau_c else loop
        W = np.zeros((nv, cols))
        j = s + tau_c                           # the command issued at s reads v(s + tau_c)
        if j < T:
            W[:, j * nv:(j + 1) * nv] = np.eye(nv)
        Pin = np.zeros((nq, cols))
        Pin[:, T * nv + i * nq:T * nv + (i + 1) * nq] = np.eye(nq)
        if s >= 0:
            Y[s * p:(s + 1) * p] = loop.C @ Z
        Q[i * nq:(i + 1) * nq] = ph.F @ Z + loop.G @ W
        Z = ph.A @ Z + loop.Bw @ W + ph.D0 @ Pin
    return LiftedUncertainty(G0=Y[:, :T * nv], Hyp=Y[:, T * nv:], Hqv=Q[:, :T * nv], Hqp=Q[:, T * nv:], nq=nq)


@dataclass(frozen=True)
class SmallGainVerdict:
    """The lifted small-gain test at one plant delay: ``certified`` when the test matrix is negative
    definite with ``weight`` ("identity" or "lyapunov") and multiplier ``multiplier``; ``margin`` minus
    its largest eigenvalue (the matrix scaled by its ``P``'s largest eigenvalue), ``nominal_rho`` the
    nominal map's spectral radius."""

    delay: int
    radius: float
    certified: bool
    weight: str
    multiplier: float
    margin: float
    nominal_rho: float


def _channels(process: Any, law: Any, delay: int, profile: np.ndarray | None = None,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(M0, U, V, H)`` of the learning's map over one trial (see the module's text); ``profile``: the PD
    law's state is then its learnt profile on those samples (a delay changing between trials)."""
    G0, Lam = _lifted_parts(process, law, delay, 0.0)         # the law's type and shapes checked here
    lifted = lifted_uncertainty(process, law, delay)
    if getattr(law, "filtered", False):
        Q = filter_matrix(law, process.samples, Lam.shape[0] // process.samples)
        QL = Q @ Lam
        return Q - QL @ G0, -QL @ lifted.Hyp, lifted.Hqv, lifted.Hqp
    if profile is not None:
        R = profile
        return np.eye(R.size) - Lam[R] @ G0[:, R], -Lam[R] @ lifted.Hyp, lifted.Hqv[:, R], lifted.Hqp
    # the paper's PD law: the error on the output samples some profile or some Delta reaches (the others
    # keep their error from trial to trial, a constant forcing of the rest)
    reach = np.flatnonzero(np.any(G0 != 0, axis=1) | np.any(lifted.Hyp != 0, axis=1))
    M0 = np.eye(reach.size) - G0[reach] @ Lam[:, reach]
    return M0, -lifted.Hyp[reach], lifted.Hqv @ Lam[:, reach], lifted.Hqp


def _test_parts(M0: np.ndarray, U: np.ndarray, V: np.ndarray, H: np.ndarray, P: np.ndarray,
                r2: float) -> tuple[np.ndarray, np.ndarray]:
    """The test matrix is ``N0 + lambda N1`` (symmetric parts)."""
    MU = np.hstack([M0, U])
    N0 = MU.T @ P @ MU
    N0[:M0.shape[1], :M0.shape[1]] -= P
    VH = np.hstack([V, H])
    N1 = r2 * VH.T @ VH
    N1[M0.shape[1]:, M0.shape[1]:] -= np.eye(H.shape[1])
    return (N0 + N0.T) / 2, (N1 + N1.T) / 2


def _largest(N: np.ndarray) -> float:
    n = N.shape[0]
    return float(eigh(N, eigvals_only=True, subset_by_index=[n - 1, n - 1], driver="evr")[0])


def lifted_small_gain(process: Any, law: Any, delay: int, radius: float, *,
                      weights: tuple[str, ...] = ("identity", "lyapunov"),
                      switching: bool = False) -> SmallGainVerdict:
    """The lifted small-gain certificate along the trial of ``law`` on a plant of delay ``delay`` for every
    ``Delta(t)`` with ``||Delta(t)|| <= radius`` repeated on every trial (see the module's text).

    ``weights``: the ``P`` tried, in order; the first that certifies is kept (only "identity" for a delay
    that changes from trial to trial: one norm for every delay). ``switching``: the test for a delay that
    changes between trials over ``process.delays``: ``P = I`` alone, and the paper's PD law judged on its
    learnt profile (the samples :func:`uncertain_profile` names), its error having no recursion of its
    own there.

    Examples
    --------
    >>> import dataclasses, ilc_control as ilc
    >>> from ilc_control.analysis.delay_robust import lifted_small_gain
    >>> proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6))
    >>> law = ilc.design_over_delays(proc, ilc.cases.paper_gains(1, "indirect")).law
    >>> [lifted_small_gain(proc, law, d, 0.05).certified for d in (3, 6)]
    [True, True]
    """
    radius = as_positive_float("radius", radius, allow_zero=True)
    delay = as_int("delay", delay, minimum=0)
    if not isinstance(weights, tuple) or not weights:
        raise ValueError(f"weights: expected a non-empty tuple of 'identity' and 'lyapunov', got {weights!r}")
    # one BLAS thread: a few dozen 600 x 600 eigenproblems, as fast on one thread, and beside other
    # processes on the cores OpenBLAS's spinning threads made them ten times slower (the test suite)
    if not isinstance(switching, bool):
        raise TypeError(f"switching: expected True or False, got {switching!r}")
    with blas_threads_limited(1):
        profile = None
        if switching:
            weights = ("identity",)
            if not getattr(law, "filtered", False):
                profile = uncertain_profile(process, law)
        return _small_gain(process, law, delay, radius, weights, profile)


def uncertain_profile(process: Any, law: Any) -> np.ndarray:
    """The PD law's profile samples that act on an output at some delay of ``process.delays``, directly
    (:func:`~ilc_control.analysis.delay.profile_samples`) or through the uncertainty: those that reach an
    uncertainty input ``q(s)`` whose ``p(s)`` reaches an output."""
    cols = np.zeros(0, dtype=int)
    for d in process.delays:
        lifted = lifted_uncertainty(process, law, d)
        nq = lifted.nq
        acts = np.any(lifted.Hyp != 0, axis=0).reshape(-1, nq).any(axis=1)       # per sample s
        rows = np.repeat(acts, nq)
        cols = np.union1d(cols, np.flatnonzero(np.any(lifted.Hqv[rows] != 0, axis=0)))
    return np.union1d(profile_samples(process, law), cols)


def _small_gain(process: Any, law: Any, delay: int, radius: float, weights: tuple[str, ...],
                profile: np.ndarray | None = None) -> SmallGainVerdict:
    M0, U, V, H = _channels(process, law, delay, profile)
    rho0 = float(np.max(np.abs(np.linalg.eigvals(M0)))) if M0.size else 0.0
    r2 = float(radius) ** 2
    best = SmallGainVerdict(delay, float(radius), False, "", 0.0, -np.inf, rho0)
    for weight in weights:
        if weight == "lyapunov":
            if rho0 >= 1:
                continue
            P = solve_discrete_lyapunov(M0.T, np.eye(M0.shape[0]))      # M0' P M0 - P = -I
        elif weight == "identity":
            P = np.eye(M0.shape[0])
        else:
            raise ValueError(f"weights: expected 'identity' or 'lyapunov', got {weight!r}")
        P = P / np.max(np.linalg.eigvalsh((P + P.T) / 2))
        N0, N1 = _test_parts(M0, U, V, H, P, r2)

        def largest(t: float) -> float:
            return _largest(N0 + np.exp(t) * N1)

        # the largest eigenvalue is convex in lambda, flat as lambda -> 0: a coarse grid in log lambda
        # first (a bracketing search started on the flat part can discard the valley), then refined
        grid = np.linspace(-30.0, 30.0, 9)
        t0 = float(grid[int(np.argmin([largest(t) for t in grid]))])
        found = minimize_scalar(largest, bounds=(t0 - 7.5, t0 + 7.5), method="bounded", options={"xatol": 2e-2})
        lam, top = float(np.exp(found.x)), float(found.fun)
        certified = top < -SMALL_GAIN_TOL and _negative_definite(N0 + lam * N1)
        verdict = SmallGainVerdict(delay, float(radius), certified, weight, lam, -top, rho0)
        if certified:
            return verdict
        if verdict.margin > best.margin:
            best = verdict
    return best


def _negative_definite(N: np.ndarray) -> bool:
    """The verdict again by another algorithm: ``-N`` has a Cholesky factor."""
    try:
        np.linalg.cholesky(-N)
    except np.linalg.LinAlgError:
        return False
    return True
