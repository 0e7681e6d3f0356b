"""Radii: the largest certified for a law, the full-information bound, the smallest destabilising.

A certified radius is an optimum, not a bisection. The S-procedure LMIs of the certificates are
homogeneous in (Lyapunov variable, multiplier), so with the multiplier fixed the radius enters
linearly, as ``s = r^2`` or ``w = 1 / r^2`` (:mod:`.causal_lmis`), and one SDP gives the largest
radius ``r*`` at which the LMI is feasible. That optimum lies on the boundary of the feasible set,
where the strict LMI fails: it is a value, not a certificate. The radius returned is therefore
``r* (1 - min(tol, 1e-3))``, or ``r* (1 - tol)`` if the certificate's own program (a strict margin,
re-checked in numpy) does not solve there: two solves per radius instead of the 7-18 of a
bisection, and within ``tol`` of the largest radius the LMI admits. An optimum the solver only
approaches (status "unknown") is of unproven accuracy: from it the radius steps up by doubling steps
until the certificate fails, then is bisected between the two. Where the certificate's program stops
short of the optimum (a design LMI with its own bound on W), it steps down the same way.

Bisection remains as the fallback, used only when the SDP does not end optimal or its value does
not certify. Every loop here has an iteration cap, and tolerances below ``1e-12`` are refused.
"""

from __future__ import annotations

import threading
from typing import Any, Callable

import numpy as np

from .._progress import long_running
from .._validation import as_positive_float, as_seed, as_tolerance
from ..exceptions import InfeasibleDesignError, NumericalFailureError
from ..laws.causal import uncertainty_of
from ..lmi import LMIProgram
from .causal_lmis import (S_CAP, _solve, solve_loop_lmi, solve_trial_lmi, stabilisability_radius_lmi,
                          stability_radius_lmi, trial_radius_lmi)
from .robust import _learning, _measure, _prepare, _trial, destabilising_search

__all__ = ["certified_radius", "stabilisability_radius", "destabilising_radius", "radius_optimum",
           "radius_from_optimum", "bisect_radius", "full_information", "Optimum", "RADIUS_CAP"]

#: the largest radius looked for; a value there means "at least this"
RADIUS_CAP = float(np.sqrt(S_CAP))
#: iteration caps: a bisection halves its bracket at most this often, a doubling at most this often
MAX_HALVINGS = 200
MAX_DOUBLINGS = 12


class Optimum(float):
    """A radius program's value as a radius, with the solver's status ("optimal" or "unknown")."""

    status: str

    def __new__(cls, value: float, status: str) -> "Optimum":
        obj = super().__new__(cls, value)
        obj.status = status
        return obj


def radius_optimum(prog: LMIProgram, sense: str, solver: str = "cvxopt", *,
                   iterations: int | None = None) -> Optimum | str:
    """The radius program's value as a radius (``sense="max"``: of ``s = r^2``, ``"min"``: of
    ``w = 1 / r^2``); "infeasible" or "failed" when there is none."""
    try:
        value, status = prog.optimum(lambda v, o: v.s if sense == "max" else v.w, sense=sense, solver=solver,
                                     iterations=iterations)
    except InfeasibleDesignError:
        return "infeasible"
    except NumericalFailureError:
        return "failed"
    if value < 0 or (sense == "min" and value == 0):
        return "failed"
    r = min(RADIUS_CAP, 1.0 / np.sqrt(value)) if sense == "min" else np.sqrt(min(value, S_CAP))
    return Optimum(float(r), status)


def radius_from_optimum(r_opt: Optimum | str, holds: Callable[[float], bool], tol: float, *,
                        first_backoff: float = 1e-3, step_down: bool = True) -> float | None:
    """A radius within ``tol`` below the optimum ``r_opt`` at which ``holds`` (the certificate), or None.

    ``r_opt`` is "infeasible" when the radius program has no solution at all (the nominal loop fails):
    then 0 if the certificate at radius 0 fails too. None asks the caller to fall back to bisection.
    """
    if r_opt == "infeasible":
        return 0.0 if not holds(0.0) else None
    if not isinstance(r_opt, Optimum):
        return None
    if r_opt <= 0:
        return 0.0 if not holds(0.0) else None
    # one margin solve at 1e-3 below the optimum, a second at the tolerance if that fails: closer to
    # the optimum the strict margin thins, and a failed try costs as much as the solve that succeeds
    # (the full-information bound at tau = 20: the certificate fails at r* (1 - 2.5e-4) and holds at
    # r* (1 - 1e-3)); a coarse tol (the radius map's 2 %) keeps the precision the SDP has
    top = float(r_opt)
    failed = None
    for back in ((first_backoff, tol) if tol > first_backoff else (tol,)):
        if holds(top * (1 - back)):
            if r_opt.status == "optimal":
                return top * (1 - back)     # nothing certifies beyond the closed LMI's optimum
            return _step(top * (1 - back), None, top, holds, tol, up=True)
        failed = top * (1 - back)
    if not step_down:
        return None
    # the certificate's program stops short of the closed LMI's optimum (a design LMI with its own
    # bound on W and strict margin: Theorem 1 at tau = 10 by 1.4 %)
    return _step(None, failed, top, holds, tol, up=False)


def _step(ok: float | None, failed: float | None, top: float, holds: Callable[[float], bool], tol: float, *,
          up: bool) -> float | None:
    """From the optimum ``top``, steps that double (down from a failure, or up from a success while
    the optimum's accuracy is unproven: status "unknown"), then a bisection between the last failure
    and the last success, to ``tol * top``. None if no bracket is found within the caps."""
    step = 2 * tol
    for _ in range(MAX_DOUBLINGS):
        r = top * (1 + step) if up else top * (1 - step)
        if not (0.5 * top < r < RADIUS_CAP):
            return None if ok is None else ok
        if holds(r):
            ok = r
            if not up:
                break
        else:
            failed = r
            if up:
                break
        step *= 2
    else:
        return None
    if ok is None or failed is None:
        return ok
    for _ in range(MAX_HALVINGS):
        if failed - ok <= tol * top:
            break
        mid = 0.5 * (ok + failed)
        ok, failed = (mid, failed) if holds(mid) else (ok, mid)
    return ok       # bracketed: the certificate fails within tol * top above it


def bisect_radius(holds: Callable[[float], bool], tol: float, hi: float = 1.0, cap: float = RADIUS_CAP) -> float:
    """The largest r with ``holds(r)``, to ``tol`` relative, assuming monotonicity in r (the fallback).

    ``hi`` is a first guess of an upper end; if it holds, the bracket grows by doubling, up to ``cap``.
    """
    if not holds(0.0):
        return 0.0
    lo = 0.0
    for _ in range(MAX_DOUBLINGS):
        if not holds(hi):
            break
        lo, hi = hi, 2 * hi
        if hi > cap:
            return float(lo)
    else:
        return float(lo)
    for _ in range(MAX_HALVINGS):
        if hi - lo <= tol * hi:
            break
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return float(lo)


def _tol(tol: Any) -> float:
    return as_tolerance("tol", tol)


@long_running("certified_radius")
def certified_radius(process: Any, gains: Any, *, model: str = "causal", part: str = "all",
                     tol: float = 1e-3) -> float:
    """The largest radius for which :func:`~ilc_control.certify`'s LMIs hold, to ``tol`` relative.

    One SDP per LMI gives the largest radius each admits (robust stability of the loop within a
    trial and, for a learning law with ``part="all"``, stability along the trial); the smaller is
    then certified, re-checked in numpy, just below (``r* (1 - min(tol, 1e-3))``, else
    ``r* (1 - tol)``). Bisection only if that fails. Radii are looked for up to :data:`RADIUS_CAP` (1000): a value there means
    "at least".

    Raises
    ------
    ValueError
        The process has no uncertainty description (there is no radius to find), or ``tol`` is
        not in ``[1e-12, 1)``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> r = ilc.certified_radius(ilc.cases.injection_molding(tau=4), ilc.cases.paper_gains(2, "indirect"),
    ...                          part="inner", tol=1e-2)
    >>> 0.3 < r < 0.5
    True
    """
    law, _ = _prepare(process, gains, None, model, part)
    tol = _tol(tol)
    if process.uncertainty is None:
        raise ValueError("process: it has no uncertainty description (D, Fa, Fb), so there is no radius to"
                         " certify; certify(process, law, radius=0) judges the nominal loop")
    loop = law.uncertain_loop(process, model, "natural")
    learning = _learning(law, part)
    trial = _trial(process, law, model) if learning else None

    def holds(r: float) -> bool:
        # a breakdown retried in other coordinates (solve_loop_lmi): one that persists is "not certified at
        # r", so the radius found is certified, perhaps short of the largest
        if solve_loop_lmi(loop, r) is None:
            return False
        if trial is None:
            return True
        Xi0, E, H, n_state = trial
        return solve_trial_lmi(Xi0, E, H, n_state, r) is not None

    t_opt: Optimum | str | None = None
    if trial is not None:
        t_opt = radius_optimum(trial_radius_lmi(*trial), "max")
        # stability along the trial binds for every learning law of the case study (0.112 against the
        # inner loop's 0.223 at tau = 10): certified just below its optimum, the inner loop included,
        # the radius is found in three solves; the inner loop's SDP only if it fails there
        if isinstance(t_opt, Optimum):
            r = radius_from_optimum(t_opt, holds, tol, step_down=False)
            if r is not None:
                return r
    r_opt = radius_optimum(stability_radius_lmi(loop), "max")
    if isinstance(r_opt, Optimum) and t_opt is not None:
        # the smaller optimum binds; a trial program without a value ("infeasible", "failed") decides
        r_opt = min(r_opt, t_opt) if isinstance(t_opt, Optimum) else t_opt
    r = radius_from_optimum(r_opt, holds, tol)
    return r if r is not None else bisect_radius(holds, tol)


# The full-information bound depends on the process alone, and the reproduction, the sweeps and
# destabilising_radius ask for it again and again: computed once per process's matrices and tol.
_BOUND_CACHE: dict[tuple, float] = {}
_BOUND_LOCK = threading.Lock()
_BOUND_CACHE_SIZE = 256


def full_information(process: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The delayed plant for full-information feedback: state ``[x; u(t-tau); ..; u(t-1)]``, its ``(Aa, Ba)``,
    the uncertainty's ``(Fx, Fu, Da)`` on that state (what :func:`stabilisability_radius` certifies)."""
    A, B = process.A, process.B
    D, Fa, Fb = uncertainty_of(process)
    n, m = B.shape
    tau = process.tau
    N = n + tau * m
    Aa = np.zeros((N, N))
    Aa[:n, :n] = A
    if tau:
        Aa[:n, n:n + m] = B
        Aa[n:N - m, n + m:] = np.eye((tau - 1) * m)
        Ba = np.vstack([np.zeros((N - m, m)), np.eye(m)])
        Fx, Fu = np.hstack([Fa, Fb, np.zeros((Fa.shape[0], (tau - 1) * m))]), np.zeros_like(Fb)
    else:
        Ba, Fx, Fu = B, Fa, Fb
    Da = np.vstack([D, np.zeros((N - n, D.shape[1]))])
    return Aa, Ba, Fx, Fu, Da


def _stabilisable(Aa: np.ndarray, Ba: np.ndarray, Fx: np.ndarray, Fu: np.ndarray, Da: np.ndarray, r: float) -> bool:
    """The certificate at radius r: a strict solution of the bisection's LMI, re-checked in numpy."""
    N, m, q = Aa.shape[0], Ba.shape[1], Da.shape[1]
    prog = LMIProgram("quadratic stabilisability (full information)")
    prog.symmetric("Q", N)
    prog.matrix("Y", m, N)
    prog.scalar("eps")

    def lmi(v, o):
        AQ = o.mm(o.c(Aa), v.Q) + o.mm(o.c(Ba), v.Y)
        FQ = r * (o.mm(o.c(Fx), v.Q) + o.mm(o.c(Fu), v.Y))
        return o.sym([[-v.Q, AQ.T, FQ.T], [-v.Q + v.eps * o.c(Da @ Da.T), None], [-v.eps * o.eye(q)]],
                     name="stabilisability")

    prog.lmi("stabilisability", lmi)
    prog.positive("Q > 0", lambda v, o: v.Q)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound("Q <= I", lambda v, o: v.Q, 1.0)
    return _solve(prog) is not None


@long_running("stabilisability_radius")
def stabilisability_radius(process: Any, *, tol: float = 1e-3) -> float:
    """The largest radius for which the delayed plant is quadratically stabilisable by full information.

    The state is ``[x; u(t-tau); ..; u(t-1)]`` and the feedback ``u = K [x; r]`` static (dynamic
    feedback does no better for quadratic stabilisation with norm-bounded uncertainty); no
    causal controller, observer-based or not, can be certified beyond it. One SDP (``minimise
    1 / r^2``), then the certificate just below ``r*``; computed once per process and ``tol``.

    Raises
    ------
    ValueError
        The process has no uncertainty description, or ``tol`` is not in ``[1e-12, 1)``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> r4 = ilc.stabilisability_radius(ilc.cases.injection_molding(tau=4), tol=1e-2)
    >>> r10 = ilc.stabilisability_radius(ilc.cases.injection_molding(tau=10), tol=1e-2)
    >>> r10 < r4
    True
    """
    tol = _tol(tol)
    if not hasattr(process, "uncertainty") or not hasattr(process, "tau"):
        raise TypeError(f"process: expected a BatchProcess, got {type(process).__name__}")
    if process.uncertainty is None:
        raise ValueError("process: it has no uncertainty description (D, Fa, Fb), so there is no radius to"
                         " bound")
    mats = full_information(process)
    key = tuple(M.tobytes() + bytes(str(M.shape), "ascii") for M in mats) + (tol,)
    with _BOUND_LOCK:
        if key in _BOUND_CACHE:
            return _BOUND_CACHE[key]

    Aa, Ba, Fx, Fu, Da = mats

    def holds(r: float) -> bool:
        return _stabilisable(Aa, Ba, Fx, Fu, Da, r)

    r = radius_from_optimum(radius_optimum(stabilisability_radius_lmi(*mats), "min"), holds, tol)
    r = r if r is not None else bisect_radius(holds, tol)
    with _BOUND_LOCK:
        if len(_BOUND_CACHE) >= _BOUND_CACHE_SIZE:
            _BOUND_CACHE.pop(next(iter(_BOUND_CACHE)))
        _BOUND_CACHE[key] = r
    return r


def _ray_root(measure: Callable[[np.ndarray], float], Delta: np.ndarray, tol: float) -> float:
    """The smallest ``t ||Delta||`` (to ``tol``) along the ray ``t Delta``, ``0 < t <= 1``, at which the
    measure reaches 1, given ``measure(Delta) >= 1``: a 1-D root of ``rho(t Delta) = 1``."""
    lo, hi = 0.0, 1.0
    if measure(0.0 * Delta) >= 1:
        return 0.0
    for _ in range(MAX_HALVINGS):
        if hi - lo <= tol * hi / 4:
            break
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if measure(mid * Delta) >= 1 else (mid, hi)
    return float(hi * np.linalg.norm(Delta, 2))


@long_running("destabilising_radius")
def destabilising_radius(process: Any, gains: Any, *, model: str = "causal", part: str = "all",
                         radius: float | None = None, tol: float = 1e-3, seed: int = 0) -> float | None:
    """The smallest radius at which a destabilising constant Delta was found (an upper bound), or None.

    The search of :func:`~ilc_control.certify` runs at ``radius`` (default twice the
    full-information bound of the process, at least 1). From a destabilising Delta the radius
    follows its ray down to where the stability measure is 1 (a 1-D root, eigenvalues only), and the
    search runs again just below it, until it finds nothing there: the radius returned has a
    destabilising Delta, and the search found none ``tol`` below it.
    """
    law, _ = _prepare(process, gains, None, model, part)
    tol, seed = as_tolerance("tol", tol), as_seed("seed", seed)
    measure = _measure(process, law, model, _learning(law, part))
    hi = (max(1.0, 2 * stabilisability_radius(process, tol=1e-2)) if radius is None
          else as_positive_float("radius", radius))
    q = law.uncertain_loop(process, model, "natural").D0.shape[1]

    def search(r: float) -> tuple[float, np.ndarray]:
        return destabilising_search(measure, q, r, seed=seed, starts=16, climbs=2, steps=25)

    worst, Delta = search(hi)
    if worst < 1:
        return None
    r = _ray_root(measure, Delta, tol)
    for _ in range(MAX_HALVINGS):
        if r == 0:
            break
        worst, Delta = search(r * (1 - tol))
        if worst < 1:
            break
        r = min(r * (1 - tol), _ray_root(measure, Delta, tol))
    return float(r)
