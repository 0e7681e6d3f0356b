"""Along the trial for the set-point learnt per delay, with the norm-bounded uncertainty: a certificate.

The rule (:mod:`ilc_control.deploy.per_delay`) keeps, for each delay ``d`` that ran, the mean of the
trials' targets ``e + G_d v`` (``G_d`` the law's set-point-to-output map at delay ``d`` on the model,
:func:`~ilc_control.laws.phases.setpoint_map`), and runs the least-squares fit ``v = P rho``,
``P = pinv([G_d], d in S)``, of the targets ``rho`` of the delays ``S`` seen. On the model the target is
``c_d``, the same in every trial: one pass per delay. On a plant whose loop at delay ``d`` has the map
``G_d + dG_d`` (the uncertainty ``Delta(t)``, ``||Delta(t)|| <= r``, the same on every trial, as the
lifted small-gain test of :mod:`.delay_robust` takes it) a trial's target is ``c_d - dG_d v``: the fit
feeds back. With ``delta`` the targets' distance from the fixed point ``rho = c - dG P rho``, a trial of
delay ``d`` whose mean has seen ``n`` trials before moves only its own block,

    delta_d <- (1 - a) delta_d - a dG_d P delta,        a = 1 / (n + 1),

so if ``||dG_d P delta|| <= beta max_j ||delta_j||`` with ``beta < 1`` for every ``d`` in ``S``, the
largest block never grows and each visit shrinks its block: an asynchronous iteration contracting in a
block maximum norm (Bertsekas and Tsitsiklis, *Parallel and Distributed Computation: Numerical Methods*,
1989, section 6.2), in any order of the delays. The targets converge (to the fixed point when every delay
of ``S`` runs again and again; a delay that stops running keeps its mean, and the others converge given
it), and so does the set-point. ``beta`` is bounded by ``sqrt(|S|)`` times the largest gain of
``dG_d P`` over the uncertainty, by the S-procedure on ``|p(s)| <= r |q(s)|`` summed over the samples
(one multiplier ``lambda``, searched on a grid of ``lambda = lambda_min (1 + e^t)`` above the least
``lambda`` with ``M > 0``, then refined: the squared bound is convex in ``lambda``, so unimodal in ``t``):
with ``Z`` the output rows of ``Hyp``, ``B = Hqv P`` and ``H = Hqp`` (:class:`.LiftedUncertainty`),

    gain^2 <= lambda_max(lambda r^2 B'B + lambda^2 r^4 B'H M^-1 H'B),   M = lambda (I - r^2 H'H) - Z'Z > 0.

No SDP is solved: the verdict is that eigenvalue, confirmed by a Cholesky factorisation of the
S-procedure's matrix at the bound found. Which seen sets are judged follows the process's
``delay_varies``: each delay alone for a constant delay, every non-empty set of the range's delays for
one that changes between trials (the set seen can stop growing at any of them). A delay that changes
within the trial has no delay to name per trial: refused.

What it does not cover: a trial whose delay is named wrong (its target is then off by
``(G_d' - G_d) v``, not a small model error), and the first trial of each new delay, which moves the
fixed point (a finite number of times). Noise is averaged by the means.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import minimize_scalar

from .._blas import blas_threads_limited
from .._validation import as_positive_float
from .delay_robust import _largest, lifted_uncertainty

__all__ = ["PerDelayCertificate", "certify_per_delay", "FIT_GAIN_TOL"]

#: the bound must stay below 1 by this much (a strict inequality with room for the rounding of the
#: 200 x 200 eigenproblems it is read from, about 1e-13 here)
FIT_GAIN_TOL = 1e-9


@dataclass(frozen=True)
class PerDelayCertificate:
    """The verdict of :func:`certify_per_delay`.

    ``bounds``: for each set of delays seen (sorted tuple), the bound ``beta`` on the largest factor
    by which one trial can move a delay's target relative to the farthest one (the largest over the
    set's delays); ``certified`` when every bound is below 1. ``worst``: the set with the largest bound.
    """

    radius: float
    varies: str
    certified: bool
    bounds: dict[tuple[int, ...], float] = field(repr=False)
    worst: tuple[int, ...]

    @property
    def bound(self) -> float:
        """The largest bound over the seen sets judged."""
        return self.bounds[self.worst]

    def __repr__(self) -> str:
        return (f"PerDelayCertificate(certified={self.certified}, radius={self.radius:g}, varies={self.varies!r},"
                f" bound={self.bound:.4g} at the delays seen {self.worst}, {len(self.bounds)} set(s) judged)")


def _fit_factor(G: np.ndarray) -> np.ndarray:
    """``R`` with ``P P' = R R'``, ``P = pinv(G)`` with the rank cut-off of :func:`numpy.linalg.lstsq`
    (``rcond=None``) that the runtime's fit uses: ``V S^-1`` over the singular values kept."""
    _, sv, Vt = np.linalg.svd(G, full_matrices=False)
    keep = sv > np.finfo(float).eps * max(G.shape) * sv[0]
    return Vt[keep].T / sv[keep]


def certify_per_delay(process: Any, law: Any, radius: float | None = None) -> PerDelayCertificate:
    """The certificate along the trial of ``Experiment(law, process, ..., learn_per_delay=True)`` for every
    ``Delta(t)`` with ``||Delta(t)|| <= radius`` (default the process's), the same on every trial, on a
    plant whose delay is in ``process.tau_range`` and varies as ``process.delay_varies`` says (see the
    module's text for what it covers).

    Examples
    --------
    >>> import dataclasses, ilc_control as ilc
    >>> proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6))
    >>> law = ilc.design_over_delays(proc, ilc.cases.paper_gains(1, "indirect")).law
    >>> cert = ilc.certify_per_delay(proc, law, radius=0.1)      # a constant delay: each delay alone
    >>> cert.certified, sorted(cert.bounds)
    (True, [(3,), (4,), (5,), (6,)])
    """
    from ..laws import IndirectLaw

    if not isinstance(law, IndirectLaw):
        raise TypeError(f"law: expected an IndirectLaw (its set-point is what is learnt per delay), got"
                        f" {type(law).__name__}")
    law.check(process)
    r = process.radius if radius is None else as_positive_float("radius", radius, allow_zero=True)
    if r > 0 and process.uncertainty is None:
        raise ValueError(f"radius: the process states no uncertainty, so only radius 0 is defined; got {r:g}")
    delays = list(process.delays)
    if len(delays) < 2:
        raise ValueError(f"process: it states one delay ({process.tau}); learning per delay needs"
                         " tau_range=(lo, hi)")
    varies = process.delay_varies
    if varies == "sample":
        raise ValueError("process: delay_varies='sample' changes the delay within a trial, so no trial has one"
                         " delay to learn for; learning per delay needs 'constant' or 'trial'")
    sets = ([(d,) for d in delays] if varies == "constant" else
            [s for k in range(1, len(delays) + 1) for s in itertools.combinations(delays, k)])
    p = process.n_outputs
    # one BLAS thread: a few hundred 200 x 200 eigenproblems, no faster on more (see delay_robust)
    with blas_threads_limited(1):
        lifted = {d: lifted_uncertainty(process, law, d) for d in delays}
        gains = {d: _Gain(lifted[d], p, r) for d in delays}
        bounds, confirmed = {}, True
        for s in sets:
            R = _fit_factor(np.vstack([lifted[d].G0[p:] for d in s]))
            found = {d: gains[d].bound(R) for d in s}
            bounds[s] = float(np.sqrt(len(s))) * max(g for g, _ in found.values())
            if bounds[s] < 1 - FIT_GAIN_TOL:
                # the verdict again by another algorithm: the S-procedure's matrix at the bound has a
                # Cholesky factor (it is positive semidefinite there, so inflated by the tolerance)
                confirmed &= all(gains[d].confirms(R, g * (1 + FIT_GAIN_TOL), lam) for d, (g, lam) in found.items())
    worst = max(bounds, key=lambda s: bounds[s])
    return PerDelayCertificate(float(r), varies, bool(bounds[worst] < 1 - FIT_GAIN_TOL and confirmed), bounds, worst)


class _Gain:
    """The S-procedure bound on the largest gain of ``dG_d P`` at one delay, for any fit ``P`` given by the
    factor ``R`` of ``P P' = R R'``: ``gain^2 <= lambda_max(R' W(lambda) R)`` (the same nonzero eigenvalues
    as ``P' W P``, on the set-point's side)."""

    def __init__(self, lifted: Any, p: int, r: float) -> None:
        Z, self.Hqv, self.H, self.r2 = lifted.Hyp[p:], lifted.Hqv, lifted.Hqp, r * r
        self.ZZ, self.E = Z.T @ Z, np.eye(self.H.shape[1]) - self.r2 * (self.H.T @ self.H)
        self.QQ, self.HQ = self.Hqv.T @ self.Hqv, self.H.T @ self.Hqv
        self.cache: dict[float, np.ndarray | None] = {}
        # M = lambda E - Z'Z > 0 needs E > 0 (r ||Hqp|| < 1) and lambda above Z'Z's largest eigenvalue
        # relative to E: the multipliers searched are lambda_min (1 + e^t)
        e = np.linalg.eigvalsh(self.E)
        self.lam_min = (float(eigh(self.ZZ, self.E, eigvals_only=True)[-1]) if r > 0 and e[0] > 0 else np.inf)

    def W(self, t: float) -> np.ndarray | None:
        """``W`` at ``lambda = lambda_min (1 + e^t)``, or None where ``M`` has no Cholesky factor."""
        if t not in self.cache:
            lam = self.lam_min * (1 + np.exp(t))
            try:
                c = np.linalg.cholesky(lam * self.E - self.ZZ)
            except np.linalg.LinAlgError:
                self.cache[t] = None
            else:
                X = np.linalg.solve(c, lam * self.r2 * self.HQ)
                W = lam * self.r2 * self.QQ + X.T @ X
                self.cache[t] = (W + W.T) / 2
        return self.cache[t]

    def squared(self, t: float, R: np.ndarray) -> float:
        W = self.W(t)
        if W is None:
            return np.inf
        N = R.T @ W @ R
        return _largest((N + N.T) / 2)

    def bound(self, R: np.ndarray) -> tuple[float, float]:
        """``(the bound on the gain, the multiplier lambda that gives it)``."""
        if self.r2 == 0:
            return 0.0, 0.0
        if not np.isfinite(self.lam_min):
            return np.inf, np.nan
        # convex in lambda, so unimodal in t: the grid (its W shared by every fit) brackets the minimum
        grid = np.arange(-12.0, 12.01, 1.5)
        vals = [self.squared(t, R) for t in grid]
        i = int(np.argmin(vals))
        found = minimize_scalar(lambda t: self.squared(t, R),
                                bounds=(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]),
                                method="bounded", options={"xatol": 5e-2})
        t = float(found.x) if found.fun < vals[i] else float(grid[i])
        return float(np.sqrt(min(found.fun, vals[i]))), float(self.lam_min * (1 + np.exp(t)))

    def confirms(self, R: np.ndarray, gain: float, lam: float) -> bool:
        """The quadratic form ``gain^2 |x|^2 - |Z p|^2 - lambda (r^2 |q|^2 - |p|^2)`` (``q = Hqv R x + Hqp p``)
        is positive definite: its matrix has a Cholesky factor."""
        if self.r2 == 0:
            return True
        B, k = self.Hqv @ R, R.shape[1]
        top = gain ** 2 * np.eye(k) - lam * self.r2 * (B.T @ B)
        cross = -lam * self.r2 * (B.T @ self.H)
        N = np.block([[top, cross], [cross.T, lam * self.E - self.ZZ]])
        try:
            np.linalg.cholesky((N + N.T) / 2)
        except np.linalg.LinAlgError:
            return False
        return True
