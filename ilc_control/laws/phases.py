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
        loop, early, late, tau_c = phase_loops(process, law, delay)
        return _constant_map(loop.A_at(Delta), early.A_at(Delta), late.A_at(Delta), loop.Bw_at(Delta), loop.C, T,
                             tau_c)
    # a delay per sample: the loops of every delay on one register, run one impulse at a time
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
        A, A0, A1, Bw = mats[int(seq[max(s, 0)])]
        j = s + tau_c                           # the command issued at s reads v(s + tau_c)
        # the impulses v(j') of j' >= j have not entered yet: their columns are zero, and stay out of the products
        live = min(j, T) * nv
        if s >= 0:
            G[s * p:(s + 1) * p, :live] = C @ Z[:, :live]
        Z[:, :live] = (A0 if s < 0 else A1 if s >= T - tau_c else A) @ Z[:, :live]
        if j < T:                               # the unit impulse of v(j): Bw into its own columns
            Z[:, j * nv:(j + 1) * nv] = Bw
    return G


def _constant_map(A: np.ndarray, A0: np.ndarray, A1: np.ndarray, Bw: np.ndarray, C: np.ndarray, T: int,
                  tau_c: int) -> np.ndarray:
    """:func:`setpoint_map` at one delay, from the loop's powers instead of one impulse at a time.

    The impulse of ``v(j)`` enters after step ``s0 = j - tau_c``; the output at ``t > s0`` is
    ``C A_{t-1} .. A_{s0+1} Bw``, with ``A0`` before ``t = 0``, ``A1`` from ``L = T - tau_c`` on and ``A``
    between. A column entering within the trial (``j >= tau_c``) thus reads ``C A^(t - s0 - 1) Bw`` up
    to ``t = L`` (the same block along each diagonal), then ``C A1^(t - L) A^(L - s0 - 1) Bw``; one entering
    before it, ``C A1^max(t - L, 0) A^min(t, L) A0^(tau_c - j - 1) Bw``. One loop over the powers of
    ``A`` builds every column (on the case study in about half the time of the impulse recursion)."""
    p, nv, L = C.shape[0], Bw.shape[1], T - tau_c
    # the early columns' states at t = 0: A0^(tau_c - j - 1) Bw, j = 0 .. tau_c - 1
    Y = [Bw]
    for _ in range(tau_c - 1):
        Y.append(A0 @ Y[-1])
    X = np.hstack([Bw] + Y[::-1]) if tau_c else Bw            # [Bw | early column 0 | .. | tau_c - 1]
    W = np.empty((L + 1,) + X.shape)
    W[0] = X
    for k in range(1, L + 1):                                  # W[k] = A^k X, k = 0 .. L
        np.dot(A, W[k - 1], out=W[k])
    CW = np.einsum("pn,knc->kpc", C, W)                        # (L + 1, p, (1 + tau_c) nv)
    CA1 = [C]
    for _ in range(tau_c - 1):                                 # C A1^m, m = 0 .. tau_c - 1
        CA1.append(CA1[-1] @ A1)
    G = np.zeros((T, p, T, nv))
    # within the trial, up to t = L: the block C A^k Bw, k = t - j + tau_c - 1 >= 0, along each diagonal
    h = np.concatenate([np.zeros((1, p, nv)), CW[:, :, :nv]])  # h[k + 1] = C A^k Bw; h[0] the zero block
    t, j = np.arange(min(L, T - 1) + 1)[:, None], np.arange(tau_c, T)[None, :]
    G[:t.size, :, tau_c:, :] = h[np.maximum(t - j + tau_c, 0)].transpose(0, 2, 1, 3)
    if tau_c:
        # after L: C A1^m A^(T - j - 1) Bw, m = t - L
        Wl = W[T - 1 - np.arange(tau_c, T), :, :nv].transpose(1, 0, 2)             # (n, columns, nv)
        for m in range(1, tau_c):
            G[L + m, :, tau_c:, :] = np.einsum("pn,njc->pjc", CA1[m], Wl)
        # the columns entering before t = 0
        early = CW[:, :, nv:].reshape(L + 1, p, tau_c, nv)
        G[:L + 1, :, :tau_c, :] = early
        for m in range(1, tau_c):
            G[L + m, :, :tau_c, :] = (CA1[m] @ W[L][:, nv:]).reshape(p, tau_c, nv)
    return G.reshape(T * p, T * nv)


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
