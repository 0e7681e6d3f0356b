"""The loop that runs on a plant of another delay than the law's, in its three phases, and its map from
the learnt profile to the output over one trial (``G_d``): what the certificates along the trial
(:mod:`ilc_control.analysis.delay`), the learning per delay and the kernel's plan of it
(:mod:`ilc_control.sim.perdelay`) read. Here, below both, so that the simulation layer may use it."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .causal import natural_loop

__all__ = ["setpoint_map", "phase_loops"]


def setpoint_map(process: Any, law: Any, delay: Any, Delta: Any = 0.0) -> np.ndarray:
    """``G_d``: the learnt profile ``v(j)`` (the set-point ``y_r(j)``, or the direct law's feed-forward
    read by the command issued at ``j - tau_c``) to the output ``y(t)``, ``t, j = 0..alpha``, stacked
    ``(T p, T m_v)``, of the loop that runs on a plant of delay ``delay`` at a constant ``Delta``.

    ``delay``: an int, or one delay per sample ``d(t)``, ``t = 0..alpha`` (the plant at ``t`` applies the
    command issued at ``t - d(t)``, ``d(0)`` before the trial, as ``run(..., delay=)`` takes it): the loops
    of every delay then share one register of ``max(d_max, tau_c)`` commands."""
    T = process.samples
    seq = _per_sample(delay, T)
    if seq is None:
        phases = {int(delay): phase_loops(process, law, delay)}
    else:
        R = max(int(seq.max()), law.design_tau(process))
        phases = {int(d): phase_loops(process, law, int(d), register=R) for d in np.unique(seq)}
    tau_c = next(iter(phases.values()))[3]
    p = process.n_outputs
    mats = {d: (loop.A_at(Delta), early.A_at(Delta), late.A_at(Delta), loop.Bw_at(Delta))
            for d, (loop, early, late, _) in phases.items()}
    C = next(iter(phases.values()))[0].C
    nv = next(iter(mats.values()))[3].shape[1]
    Z = np.zeros((C.shape[1], T * nv))          # one column per unit impulse of v(j), channel c
    G = np.zeros((T * p, T * nv))
    for s in range(-tau_c, T):
        A, A0, A1, Bw = mats[int(delay) if seq is None else int(seq[max(s, 0)])]
        j = s + tau_c                           # the command issued at s reads v(s + tau_c)
        # the impulses v(j') of j' >= j have not entered yet: their columns are zero, and stay out of the products
        live = min(j, T) * nv
        if s >= 0:
            G[s * p:(s + 1) * p, :live] = C @ Z[:, :live]
        Z[:, :live] = (A0 if s < 0 else A1 if s >= T - tau_c else A) @ Z[:, :live]
        if j < T:                               # the unit impulse of v(j): Bw into its own columns
            Z[:, j * nv:(j + 1) * nv] = Bw
    return G


def _per_sample(delay: Any, T: int) -> np.ndarray | None:
    """None for one delay (an int); else the ``T`` delays of a per-sample sequence, checked."""
    if np.ndim(delay) == 0:
        return None
    seq = np.asarray(delay)
    if seq.shape != (T,) or not np.issubdtype(seq.dtype, np.integer) or seq.min() < 0:
        raise ValueError(f"delay: expected an int or {T} delays (one per sample, integers from 0), got"
                         f" {seq.dtype} of shape {seq.shape}")
    return seq


def phase_loops(process: Any, law: Any, delay: int, register: int | None = None) -> tuple[Any, Any, Any, int]:
    """The loop that runs on a plant of delay ``delay`` in its three phases, ``(loop, early, late, tau_c)``:
    within the trial; before ``t = 0`` (the controller blind); where its commands would reach a plant of
    the law's own delay ``tau_c`` after the trial (silent). ``register``: one register length for the
    loops of several delays (see :func:`~ilc_control.laws.causal.natural_loop`)."""
    tau_c = law.design_tau(process)
    ctrl = law.controller(process)
    loop = natural_loop(process, ctrl, delay=delay, register=register)
    p = process.n_outputs
    # before t = 0 the controller measures nothing (the runtime takes y = 0 there): its y channel off
    blind = dataclasses.replace(ctrl, By=_without_y(ctrl.By, p), Dy=_without_y(ctrl.Dy, p))
    early = natural_loop(process, blind, delay=delay, register=register)
    # the last tau_c commands would reach a plant of the law's delay after the trial: the runtime
    # issues zeros there, which a plant of a shorter delay still feels within the trial
    silent = dataclasses.replace(ctrl, Cc=0 * ctrl.Cc, Dy=0 * ctrl.Dy, Dw=0 * ctrl.Dw)
    return loop, early, natural_loop(process, silent, delay=delay, register=register), tau_c


def _without_y(M: np.ndarray, p: int) -> np.ndarray:
    M = np.array(M, dtype=float)
    M[:, :p] = 0.0
    return M
