"""An inner loop for a delay known only to a range: Theorem 1's gains re-tuned so that the loop of every
delay of the range is stable, then certified by the robust-stability LMIs over the delay vertices.

Theorem 1 designs the observer, predictor and feedback for one delay; one sample off, its loop is
unstable (the paper's Case 1 loop at tau = 4 has spectral radius 1.48 at delay 3). With the plant's delay
``d`` apart from the predictor's ``tau_c``, the loop matrix of each delay is affine in the gains
``(L, K1, K2)`` (no product of two gains appears: the observer's rows carry ``L``, the command's row
``K1, K2``), but the stability of all of them together is bilinear in the gains and a Lyapunov matrix,
so no single LMI designs them. The design here is the fixed-structure route of the field (the
controller's few gains searched on the worst spectral radius over the range, nonsmooth, from Theorem 1's
gains: Burke, Henrion, Lewis, Overton, "HIFOO - a MATLAB package for fixed-order controller design and
H-infinity optimization", IFAC ROCOND 2006, by Nelder-Mead here, the gains being few), and its
certificate the LMIs over the delay vertices: each delay's robust-stability LMI with its own Lyapunov
matrix (a delay constant within the trial: ``delay_varies`` "constant" or "trial"), or one matrix common
to all on a shared command register (``"sample"``; Hetel, Daafouz, Iung, IEEE TAC 51(10), 2006), with the
S-procedure multiplier of the norm-bounded ``Delta`` at the radius. Nothing is returned that the LMIs do
not certify, re-checked in numpy at the solution.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np
from scipy.optimize import minimize

from ..analysis.causal_lmis import solve_balanced, switched_stability_lmi
from ..exceptions import DesignError, InfeasibleDesignError, NumericalFailureError, Status
from ..laws.causal import natural_loop
from .result import Design

__all__ = ["range_inner_loop"]

#: Nelder-Mead restarts from its last point while one improves the worst radius by more than this
#: fraction (a restart rebuilds the simplex around the point: the method's remedy for a collapsed one)
RESTART_GAIN = 1e-4
MAX_RESTARTS = 4


class _AffineLoops:
    """Every delay's loop matrix (at each frozen ``Delta = kappa I``) as ``A0 + sum_i theta_i A_i`` in the
    law's gains ``theta``, built from the loops themselves and checked affine at a random point."""

    def __init__(self, process: Any, law: Any, kappas: tuple[float, ...], register: int | None) -> None:
        self.process, self.law, self.register, self.kappas = process, law, register, kappas
        self.names = law.GAINS
        self.shapes = [np.shape(getattr(law, k)) for k in self.names]
        self.theta0 = np.concatenate([np.asarray(getattr(law, k), dtype=float).ravel() for k in self.names])
        k = self.theta0.size
        at = [self._matrices(np.zeros(k))] + [self._matrices(e) for e in np.eye(k)]
        self.A0 = at[0]
        self.Ai = np.stack([a - at[0] for a in at[1:]])            # (k, vertices, N, N) where N is shared
        probe = np.random.default_rng(0).normal(size=k)
        err = float(np.max(np.abs(self._matrices(probe) - self.matrices(probe))))
        if err > 1e-9 * (1 + float(np.max(np.abs(self.A0)))):
            raise DesignError(f"the loop is not affine in the gains (error {err:.3g}): the range design assumes it",
                              status=Status.NOT_AFFINE)

    def law_of(self, theta: np.ndarray) -> Any:
        parts, i = {}, 0
        for name, shape in zip(self.names, self.shapes):
            n = int(np.prod(shape))
            parts[name] = np.asarray(theta[i:i + n]).reshape(shape)
            i += n
        return dataclasses.replace(self.law, **parts)

    def loops(self, theta: np.ndarray) -> dict[int, Any]:
        ctrl = self.law_of(theta).controller(self.process)
        return {d: natural_loop(self.process, ctrl, delay=d, register=self.register) for d in self.process.delays}

    def _matrices(self, theta: np.ndarray) -> np.ndarray:
        """The loop matrices of every (delay, kappa) built anew: the reference the affine form is checked on."""
        mats = [loop.A_at(k) for loop in self.loops(theta).values() for k in self.kappas]
        return _padded(mats)

    def matrices(self, theta: np.ndarray) -> np.ndarray:
        return self.A0 + np.tensordot(theta, self.Ai, axes=1)


def _padded(mats: list[np.ndarray]) -> np.ndarray:
    """The loops of several delays differ in size (the register): zero-padded into one stack, which adds
    eigenvalues 0 and leaves every spectral radius as it is."""
    N = max(m.shape[0] for m in mats)
    out = np.zeros((len(mats), N, N))
    for i, m in enumerate(mats):
        out[i, :m.shape[0], :m.shape[0]] = m
    return out


def _worst(mats: np.ndarray, pairs: bool) -> float:
    """The largest spectral radius over the loops; with ``pairs`` also of every product of two (a delay that
    switches at every sample, per sample: a periodic sequence of period 2), a necessary condition of the
    common Lyapunov function the certificate then needs."""
    rho = float(np.max(np.abs(np.linalg.eigvals(mats))))
    if pairs:
        prods = np.stack([a @ b for a, b in itertools.combinations(mats, 2)])
        rho = max(rho, float(np.max(np.abs(np.linalg.eigvals(prods)))) ** 0.5)
    return rho


def _uncertified(loops: dict[int, Any], radius: float, common: bool) -> str:
    """What the LMIs do not certify: the delays whose own LMI has no solution, or the common matrix."""
    if common:
        return "no Lyapunov matrix common to all the delays (the switched LMI) certifies them"
    bad = []
    for d, loop in loops.items():
        try:
            switched_stability_lmi([loop], radius).solve()
        except DesignError:
            bad.append(d)
    return f"the robust-stability LMI has no solution at the delays {bad}"


def range_inner_loop(process: Any, nominal: Design, radius: float) -> Design:
    """The inner loop of ``nominal``'s structure re-tuned for every delay of ``process.delays`` (see the
    module's text); :class:`InfeasibleDesignError` naming the delays where the best gains found leave a
    spectral radius ``>= 1``, or that no Lyapunov matrix certifies."""
    delays, varies = process.delays, process.delay_varies
    law0: Any = nominal.law
    tau_c = law0.design_tau(process)
    common = varies == "sample"
    register = max(delays[-1], tau_c) if common else None
    kappas = (0.0,) if radius == 0 or process.uncertainty is None else (0.0, radius, -radius)
    form = _AffineLoops(process, law0.with_tau(tau_c), kappas, register)
    theta, worst = form.theta0, _worst(form.matrices(form.theta0), common)
    start = worst
    for _ in range(MAX_RESTARTS):
        res = minimize(lambda th: _worst(form.matrices(th), common), theta, method="Nelder-Mead",
                       options={"maxiter": 600 * theta.size, "xatol": 1e-9, "fatol": 1e-12})
        gain = worst - float(res.fun)
        if gain > 0:
            theta, worst = np.asarray(res.x), float(res.fun)
        if gain <= RESTART_GAIN * worst:
            break
    loops = form.loops(theta)
    rho = {d: max(float(np.max(np.abs(np.linalg.eigvals(loop.A_at(k))))) for k in kappas)
           for d, loop in loops.items()}
    span = f"{delays[0]}..{delays[-1]}"
    if max(rho.values()) >= 1:
        bad = [d for d, v in rho.items() if v >= 1]
        raise InfeasibleDesignError(
            f"design_inner_loop: no gains of the {law0.structure} structure found that stabilise the loop at the"
            f" delays {bad} of the range {span} (radius {radius:g}); the best found leave spectral radii "
            + ", ".join(f"{rho[d]:.4f} at {d}" for d in bad), status=Status.RANGE_NOT_COVERED)
    try:
        sol = solve_balanced(lambda ls: switched_stability_lmi(ls, radius, common=common), list(loops.values()),
                             shared=common)
    except NumericalFailureError:
        raise                               # a breakdown is not an infeasibility: said as it is
    except DesignError as exc:
        raise InfeasibleDesignError(
            f"design_inner_loop: the gains found stabilise every delay of {span} at Delta = 0 and +-{radius:g} I"
            f" (worst spectral radius {max(rho.values()):.4f}), but {_uncertified(loops, radius, common)} at radius"
            f" {radius:g}: ask for a smaller radius or a narrower range", status=Status.RANGE_NOT_COVERED) from exc
    law = dataclasses.replace(form.law_of(theta), source=(
        f"designed over delays {span} ({varies}): Theorem 1's {law0.structure} loop for delay {tau_c} re-tuned for the worst"
        f" spectral radius over the range, certified by the robust-stability LMIs at every delay, radius {radius:g}"))
    nominal_proc = dataclasses.replace(process, tau_range=None, delay_varies="constant")
    checks = {"LMIs over the delay vertices re-checked": bool(sol.certificate.holds),
              "spectral radius < 1 at every delay": True}
    measures = {"spectral_radius": max(rho.values()), "theorem1_spectral_radius": start,
                **{f"spectral_radius_delay_{d}": v for d, v in rho.items()}}
    return Design(law=law, lmi=(f"robust stability at every delay {span} ("
                                + ("one Lyapunov matrix, a shared register" if common else "each its own Lyapunov matrix")
                                + f") at the gains searched from Theorem 1 (14) {nominal.formulation}"),
                  radius=radius, gamma=None, certificate=sol.certificate, checks=checks, solution=sol,
                  closed_loop=law.causal_disturbance_loop(nominal_proc), measures=measures,
                  formulation=nominal.formulation)
