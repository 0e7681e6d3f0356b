"""The parts the range designs share (:mod:`.delay_range` for a delay constant or changing between trials,
:mod:`.moving_range` for one moving within the trial): the result type, the grid of detuned loops stable at
every delay, the filtered learning law, the lifted maps of the learnt profile and what they cost."""

from __future__ import annotations

import dataclasses
import itertools
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..analysis.delay import update_matrix, filter_matrix, setpoint_map
from ..analysis.robust import RobustCertificate
from ..exceptions import InfeasibleDesignError, Status
from ..laws import DirectLaw, IndirectLaw
from ..laws.causal import natural_loop

__all__ = ["RangeDesign", "SCALES", "OBSERVER_SCALES"]

#: the inner loop's feedback (K1, K2) scaled by these, the largest first
SCALES = (1.0, 0.5, 0.3, 0.2, 0.1)
#: the observer gain scaled by these
OBSERVER_SCALES = (1.0, 0.5)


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
