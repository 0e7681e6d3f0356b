"""The certified learning rate: how fast the error must fall from trial to trial, over the whole
uncertainty ball.

Stability along the trial (30) says that the error's weighted energy over a trial decreases from
one trial to the next. Asking more of the pass block,
``Xi' S Xi - diag(S_state, lam^2 S_pass) < 0`` with ``S = diag(S_state, S_pass)`` (for every
``||Delta|| <= radius``, by the S-procedure), makes it decrease by at least ``lam^2``: summed
along a trial whose increment state starts at zero (identical initial conditions, a repeated
uncertainty), the state terms telescope to a non-negative value and

    ||e_k||_{S_pass} <= lam^k ||e_0||_{S_pass},  so  ||e_k|| <= c lam^k ||e_0||,  c = sqrt(cond(S_pass)),

in the 2-norm over the trial. ``lam`` is quasi-convex in the LMI (a generalised eigenvalue
problem), found by bisection; each step is a solve of the certificate's own program, re-checked
in numpy. The trials this implies, ``k = ceil(log(f / c) / log(lam))`` to bring the error to a
fraction ``f`` of the first trial's, are an upper bound: a simulation of a worst realisation
learns at least this fast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._progress import long_running
from .._validation import as_positive_float, as_tolerance
from .causal_lmis import solve_loop_lmi, solve_trial_lmi
from .radii import MAX_HALVINGS
from .robust import _prepare, _trial

__all__ = ["Rate", "certified_rate", "rate_certificate", "rate_bisection"]


@dataclass(frozen=True)
class Rate:
    """A certified trial-to-trial rate: ``||e_k|| <= constant * rate^k * ||e_0||`` (2-norm over a trial)
    for every ``||Delta|| <= radius`` repeated from trial to trial.

    ``rate`` is None when the law is not certified at the radius at all (the loop within a trial or
    stability along the trial fails); ``constant`` is ``sqrt(cond(S_pass))`` of the certificate.
    """

    rate: float | None
    constant: float
    radius: float
    tol: float

    @property
    def certified(self) -> bool:
        return self.rate is not None

    def trials_to(self, fraction: float) -> int | None:
        """The trials after which the certificate guarantees ``||e_k|| <= fraction * ||e_0||``; None
        when it guarantees none (not certified, or rate 1)."""
        f = as_positive_float("fraction", fraction)
        if self.rate is None or (self.rate >= 1 and self.constant > f):
            return None     # not certified, or stable along the trial without a contraction proven
        if self.constant <= f:
            return 0
        if self.rate <= 0:
            return 1
        return int(math.ceil(math.log(f / self.constant) / math.log(self.rate) - 1e-12))

    def to_dict(self) -> dict[str, Any]:
        return {"rate": self.rate, "constant": self.constant, "radius": self.radius, "tol": self.tol,
                "trials_to_1%": self.trials_to(0.01), "trials_to_0.1%": self.trials_to(0.001)}


def rate_bisection(feasible: Any, tol: float) -> tuple[float, Any] | None:
    """The smallest rate in (0, 1] at which ``feasible(lam)`` gives a solution (not None), to ``tol``
    absolute, and that solution; None when rate 1 has none. Feasibility is monotone in the rate (a
    larger rate asks less of the same certificate)."""
    best = feasible(1.0)
    if best is None:
        return None
    lo, hi = 0.0, 1.0
    for _ in range(MAX_HALVINGS):
        if hi - lo <= tol:
            break
        mid = 0.5 * (lo + hi)
        sol = feasible(mid)
        if sol is None:
            lo = mid
        else:
            hi, best = mid, sol
    return hi, best


def _pass_constant(S2: np.ndarray) -> float:
    w = np.linalg.eigvalsh(0.5 * (S2 + S2.T))
    return float(np.sqrt(w[-1] / w[0])) if w[0] > 0 else float("inf")


@long_running("certified_rate")
def certified_rate(process: Any, gains: Any, *, radius: float | None = None, model: str = "causal",
                   tol: float = 1e-3) -> Rate:
    """The smallest trial-to-trial rate a learning law is certified for, over ``||Delta|| <= radius``.

    Parameters
    ----------
    process : BatchProcess
    gains : IndirectLaw or DirectLaw, or a design result carrying one
    radius : float, optional
        Default: the radius a design was made for, else the process's own.
    model : {"causal", "delay_free"}
        The loop that runs (default), or the paper's delay-free model.
    tol : float
        Absolute accuracy of the rate (bisection), in ``[1e-12, 1)``.

    Returns
    -------
    Rate
        ``rate`` (None if the law is not certified at the radius), ``constant`` and
        ``trials_to(fraction)``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> rate = ilc.certified_rate(proc, ilc.cases.paper_gains(2, "indirect"), radius=0.1, tol=1e-2)
    >>> 0 < rate.rate < 1
    True
    """
    law, r = _prepare(process, gains, radius, model, "all")
    tol = as_tolerance("tol", tol)
    trial = _learning_trial(process, law, r, model)
    found = None if trial is None else rate_bisection(lambda lam: _rate_solution(trial, r, lam), tol)
    if found is None:
        return Rate(None, float("inf"), r, tol)
    lam, sol = found
    return Rate(float(lam), _pass_constant(sol.values["S2"]), r, tol)


def rate_certificate(process: Any, gains: Any, rate: float, *, radius: float | None = None,
                     model: str = "causal") -> Rate:
    """Whether the certificate's LMI holds at a given ``rate`` (two solves, no bisection): a
    :class:`Rate` at that rate, or with ``rate=None`` when it does not hold."""
    law, r = _prepare(process, gains, radius, model, "all")
    lam = as_positive_float("rate", rate)
    if lam > 1:
        raise ValueError(f"rate: expected a rate in (0, 1], got {rate!r}")
    trial = _learning_trial(process, law, r, model)
    sol = None if trial is None else _rate_solution(trial, r, lam)
    if sol is None:
        return Rate(None, float("inf"), r, 0.0)
    return Rate(lam, _pass_constant(sol.values["S2"]), r, 0.0)


def _rate_solution(trial: tuple, radius: float, lam: float) -> Any:
    """(30) at rate ``lam`` solved (a breakdown retried in other coordinates), ``S2`` in the coordinates of
    ``trial``, or None."""
    Xi0, E, H, n_state = trial
    return solve_trial_lmi(Xi0, E, H, n_state, radius, rate=lam)


def _learning_trial(process: Any, law: Any, r: float, model: str) -> tuple | None:
    """The law's repetitive process, or None if the loop within a trial is not certified at ``r``."""
    if not hasattr(law, "learning_gains"):
        raise TypeError(f"gains: a learning law (IndirectLaw or DirectLaw) has a rate; got {type(law).__name__}")
    if solve_loop_lmi(law.uncertain_loop(process, model, "natural"), r) is None:
        return None
    return _trial(process, law, model)
