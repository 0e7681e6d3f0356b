"""The trial kernel: whole ILC experiments (a block of realisations, all trials) in one compiled call.

The loop simulated is the causal one of ERRATA B2-B3:

* plant ``x(t+1) = (A + kappa(t) D Fa) x(t) + (B + kappa(t) D Fb) u(t - tau) + Bd d(t)``, ``y = C x``;
* observer of the current state driven by the delayed input,
  ``xh(t+1) = A xh(t) + B u(t - tau) + L (y(t) - C xh(t))``;
* tau-step predictor ``x_p(t) = A^tau xh(t) + sum_j A^(tau-1-j) B u(t - tau + j)``;
* a command ``u(t)`` for ``t = -tau .. alpha - tau``: the first tau commands are issued
  before the trial starts, while the plant is known to be at rest (``xh = 0``).

With ``tau = 0`` and ``measured=True`` the indirect kernel is the paper's delay-free
model (11) instead: the K1 term acts on the measured output ``y(t)``.

Why compiled: a trial is a 200-step recursion whose coefficients change every step (the uncertainty is
time-varying): it cannot be vectorised along time, and a Python loop per step costs ~1000x more.

Layout (measured, see benchmarks/bench_kernel.py): the realisations are the *innermost* axis
of every state array, ``x[state, realisation]``, so each line of the recursion is a loop over
a block of independent realisations that the compiler vectorises; a coefficient that is zero (the delay
registers of an augmented plant, the uncertainty outside ``D``) skips its loop. The predictor is advanced recursively,
``x_p(t+1) = A x_p(t) + B u(t) + A^tau L (y(t) - C xh(t))`` (exact: it follows from the
definition and the observer), and recomputed from its definition every tau samples so that
rounding cannot grow through an unstable ``A``: its cost per sample does not grow with tau.
RMS (57) is summed inside the kernel, so a run that keeps only the RMS stores no signal. The block
kernels release the GIL (blocks of one run are independent and run on threads). Every kernel runs without
numba's runtime (``_nrt=False``): no reference counting of the arrays its expressions and calls touch
(atomic instructions; measured at half of a single run's time), so it cannot allocate: its work arrays
are made in Python (:func:`ilc_control.sim.forms.work_of`), sparing the compile of ``np.zeros``.
The set-point learnt per delay (``pd*``) is :mod:`ilc_control.sim.perdelay_kernel`'s.
No fast-math: the lines are loops over independent realisations, which vectorise without reordering any
sum (measured: no slower), and the serial kernels of :mod:`ilc_control.sim.serial` give the same numbers.

The Python side (what is passed, in which blocks) is :mod:`ilc_control.sim.engine`. Arrays passed
in: kappa ``(Mb or 1, K or 1, T)``, disturbance ``(Mb or 1, K or 1, nd, T)`` for the block of Mb
realisations; an axis of length 1 means "the same for every realisation / trial". The block
kernels may instead draw kappa and the disturbance's random part themselves, as numpy would
(:mod:`ilc_control.sim.pcg`; the draw spec ``gen, genf``), keeping kappa in ``kappa_out``
``(M, K or 1, T)`` when it has rows. Signals kept are written to ``(K kept, channels, T, M)``
arrays at realisation offset ``i0``; inputs as they reach the plant, ``u(t - d(t))`` (``delays``: the
plant's own delay ``(K or 1, T or 1)``, the law's ``tau`` unless a run says otherwise).
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel_jit
from .learnfilter import _direct_feedforward_block, _pd_update_block, _zero_phase_block
from .pcg import KAPPA_DRAWN_ONCE, KAPPA_DRAWN_PER_TRIAL, _draw_disturbance, _draw_kappa, _start_states
from .perdelay_kernel import _fit_block, _target_block

__all__ = ["KEEP", "BLOCK", "OVERFLOW"]

#: what a run stores: the RMS only, the last trial's signals too, or every trial's signals
KEEP = {"rms": 0, "last": 1, "all": 2}
#: realisations per kernel call: the state of a block stays in the L2 cache (measured: 128-1024 within 10 %)
BLOCK = 256
#: Beyond this magnitude the squares of the RMS (57) overflow: the realisation has overflowed.
OVERFLOW = 1e150


# --- one line of the recursion for a block of realisations: out[a, :] (+)= sum_b M[a, b] v[b, :] ---

@kernel_jit()
def _matvec(Mat, v, out, add):
    for a in range(Mat.shape[0]):
        if not add:
            out[a, :] = 0.0
        for b in range(Mat.shape[1]):
            c = Mat[a, b]
            if c != 0.0:
                for i in range(v.shape[1]):
                    out[a, i] += c * v[b, i]


@kernel_jit()
def _copy(src, dst):
    # dst[...] = src for arrays of one shape: a slice assignment would compile numpy's broadcasting,
    # whose error message alone (string formatting) was seconds of the cold compile.
    a = src.reshape(src.size)
    b = dst.reshape(dst.size)
    for i in range(a.shape[0]):
        b[i] = a[i]


@kernel_jit()
def _predict(Atau, Phi, xh, hist, t, xp):
    # x_p(t) from its definition; the command u(s) sits at hist[s + tau], so u(t - tau + j)
    # is hist[t + j]; commands before -tau are 0.
    _matvec(Atau, xh, xp, False)
    for j in range(Phi.shape[0]):
        if t + j >= 0:
            _matvec(Phi[j], hist[t + j], xp, True)


@kernel_jit()
def _advance_predictor(A, B, AtL, xp, u, innov, xpn):
    # x_p(t+1) = A x_p(t) + B u(t) + A^tau L innov(t)
    _matvec(A, xp, xpn, False)
    _matvec(B, u, xpn, True)
    _matvec(AtL, innov, xpn, True)
    _copy(xpn, xp)


@kernel_jit()
def _step(A, B, C, Bd, dA1, dB1, L, kap, x, xh, v, vo, y, d, xn, xhn, innov):
    # One sample of the plant (input v) and the observer (vo: v unless the plant's delay is another).
    Mb = x.shape[1]
    _matvec(C, xh, innov, False)
    for c in range(y.shape[0]):
        for i in range(Mb):
            innov[c, i] = y[c, i] - innov[c, i]
    _matvec(A, x, xn, False)
    _matvec(B, v, xn, True)
    _matvec(Bd, d, xn, True)
    for a in range(x.shape[0]):
        for b in range(x.shape[0]):
            c = dA1[a, b]
            if c != 0.0:
                for i in range(Mb):
                    xn[a, i] += kap[i] * c * x[b, i]
        for b in range(v.shape[0]):
            c = dB1[a, b]
            if c != 0.0:
                for i in range(Mb):
                    xn[a, i] += kap[i] * c * v[b, i]
    _matvec(A, xh, xhn, False)
    _matvec(B, vo, xhn, True)
    _matvec(L, innov, xhn, True)
    _copy(xn, x)
    _copy(xhn, xh)


@kernel_jit()
def _plant_only(A, B, x, v, xn):
    # before the trial, on a plant of a shorter delay than the law's (no disturbance, kappa 0)
    _matvec(A, x, xn, False)
    _matvec(B, v, xn, True)
    _copy(xn, x)


@kernel_jit()
def _arrival(delays, k, t, lead):
    # the hist index of the command reaching the plant at t (delay d(k, t)); outside 0..T-1 none does
    row = min(k, delays.shape[0] - 1)
    d = delays[row, min(max(t, 0), delays.shape[1] - 1)]
    return t - d + lead


@kernel_jit()
def _gather(kappa, dist, k, kap, dd, gen, genf, state, kappa_out, i0):
    # The block's kappa(t) and d(t) of trial k, realisations innermost: kap (T, Mb), dd (T, nd, Mb);
    # drawn here when the draw spec gen says so (see pcg), else read from the arrays.
    kmode, drawn_d = int(gen[0]), int(gen[1]) > 0
    if k == 0 and (kmode > 0 or drawn_d):
        _start_states(gen, state)
    if kmode == KAPPA_DRAWN_PER_TRIAL or (kmode == KAPPA_DRAWN_ONCE and k == 0):
        _draw_kappa(gen, genf, state, k, kap, kappa_out, i0)
    if drawn_d:
        _draw_disturbance(gen, genf, state, dist, dd)
    # what is read is read again only when it changes from trial to trial
    read_k = kmode == 0 and (k == 0 or kappa.shape[1] > 1)
    read_d = not drawn_d and (k == 0 or dist.shape[1] > 1)
    kk = min(k, kappa.shape[1] - 1)
    dk = min(k, dist.shape[1] - 1)
    for i in range(kap.shape[1]):
        ki = min(i, kappa.shape[0] - 1)
        di = min(i, dist.shape[0] - 1)
        for t in range(kap.shape[0]):
            if read_k:
                kap[t, i] = kappa[ki, kk, t]
            if read_d:
                for c in range(dd.shape[1]):
                    dd[t, c, i] = dist[di, dk, c, t]


@kernel_jit()
def _measure(C, x, r, t, y, e, sq, bad):
    # y = C x; e(t) = r(t) - y(t); the RMS sum over t >= 1; overflow flagged per realisation.
    _matvec(C, x, y, False)
    for c in range(y.shape[0]):
        for i in range(y.shape[1]):
            err = r[c, t] - y[c, i]
            e[c, i] = err
            if t >= 1:
                sq[i] += err * err
            if not np.abs(y[c, i]) <= OVERFLOW:     # NaN fails the comparison too
                bad[i] = True


@kernel_jit()
def _store(keep, k, K, t, i0, a, out):
    # keep: 0 nothing, 1 the last trial, 2 every trial; out (K kept, channels, T, M)
    if keep == 2 or (keep == 1 and k == K - 1):
        kk = k if keep == 2 else 0
        for c in range(a.shape[0]):
            for i in range(a.shape[1]):
                out[kk, c, t, i0 + i] = a[c, i]


@kernel_jit()
def _end_trial(k, sq, bad, dead, T, rms_out, i0, e_prev):
    # RMS of trial k; a realisation that overflowed is dead from the next trial on (its later
    # trials are NaN: nothing after an overflow is a number), and stops feeding the learning law.
    for i in range(sq.shape[0]):
        if dead[i] >= 0:
            rms_out[i0 + i, k] = np.nan
        else:
            rms_out[i0 + i, k] = np.sqrt(sq[i] / (T - 1))
            if bad[i]:
                dead[i] = k
        if dead[i] >= 0:
            e_prev[:, :, i] = 0.0
        sq[i] = 0.0
        bad[i] = False


@kernel_jit()
def _kill(dead, keep, K, i0, out):
    # NaN for the signals kept of the trials after an overflow
    for i in range(dead.shape[0]):
        if dead[i] >= 0 and keep > 0:
            first = dead[i] + 1 if keep == 2 else (0 if dead[i] < K - 1 else out.shape[0])
            for k in range(first, out.shape[0]):
                for c in range(out.shape[1]):
                    for t in range(out.shape[2]):
                        out[k, c, t, i0 + i] = np.nan


@kernel_jit(nogil=True)
def _indirect_block(A, B, C, Bd, dA1, dB1, L, K1, K2, G, K3, K4, elead, qpole, Atau, Phi, AtL, measured, lead, start,
                    r, delays, pdG, pdF, pdslot, pdw, pdfit, pdtg, pdtmp, kappa, dist, gen, genf, kappa_out, K, keep,
                    i0, y_out, u_out, s_out, rms_out, work):
    # work: forms.indirect_block_work(...). The command issued at t reads y_r(t + lead) and is stored
    # at hist[t + lead]; the plant (and observer) run from t = start: 0 for the predictor structure
    # (the kernel's plant has the delay), -lead for an augmented plant whose state holds the input
    # register.
    # G = K2 - K1 C: the inner law on the predicted state, u = K1 y_r + G x_p.
    p, T = r.shape
    m = B.shape[1]
    tau = Phi.shape[0]
    reset = max(tau, 1)
    S, Yw, vzero, dzero, hist, yr, e_prev, kap, kzero, dd, sq, bad, dead, state = work
    Mb = sq.shape[0]
    x, xh, xn, xhn, xp, xpn = S[0], S[1], S[2], S[3], S[4], S[5]
    y, innov = Yw[0], Yw[1]
    for k in range(K):
        if k > 0:
            ps = pdslot[k - 1]          # learnt per delay (perdelay_kernel): the target before the update
            if ps >= 0:
                _target_block(pdG[ps], e_prev, yr, pdtg[ps], pdw[k - 1], pdtmp)
            _pd_update_block(yr, e_prev, K3, K4, elead)
            if qpole > 0.0:
                _zero_phase_block(yr, qpole)
            if ps >= 0:
                _fit_block(pdF[pdfit[k - 1]], pdtg, yr, pdtmp)
        _gather(kappa, dist, k, kap, dd, gen, genf, state, kappa_out, i0)
        x[:, :] = 0.0
        xh[:, :] = 0.0
        xp[:, :] = 0.0
        y[:, :] = 0.0
        innov[:, :] = 0.0
        hist[:, :, :] = 0.0
        for t in range(-lead, T):
            if t >= start and t >= 0:
                _measure(C, x, r, t, y, e_prev[t], sq, bad)
                _store(keep, k, K, t, i0, y, y_out)
                _store(keep, k, K, t, i0, yr[t], s_out)
            elif t >= start:
                _matvec(C, x, y, False)
            if t + lead < T:
                if tau == 0:
                    _copy(xh, xp)
                elif (t + lead) % reset == 0:
                    _predict(Atau, Phi, xh, hist, t + lead - tau, xp)
                u = hist[t + lead]
                _matvec(K1, yr[t + lead], u, False)
                if measured:
                    for a in range(m):
                        for b in range(p):
                            c = K1[a, b]
                            for i in range(Mb):
                                u[a, i] -= c * y[b, i]
                    _matvec(K2, xp, u, True)
                else:
                    _matvec(G, xp, u, True)
            # the command the plant receives now (its delay d(k, t)); the observer's model reads u(t - tau)
            jp = _arrival(delays, k, t, lead)
            vp = hist[jp] if 0 <= jp < T else vzero
            if t >= start:
                j = t - tau + lead
                vt = hist[j] if j < T else vzero
                if t >= 0:
                    _store(keep, k, K, t, i0, vp if start == 0 else hist[t], u_out)
                    _step(A, B, C, Bd, dA1, dB1, L, kap[t], x, xh, vp, vt, y, dd[t], xn, xhn, innov)
                else:
                    # before the trial: the plant at rest, no disturbance; the uncertainty acts on
                    # x and u(t - tau), both still zero, so kappa does not matter
                    _step(A, B, C, Bd, dA1, dB1, L, kzero, x, xh, vp, vt, y, dzero, xn, xhn, innov)
            elif jp >= 0:
                _plant_only(A, B, x, vp, xn)
            if tau > 0 and t + lead + 1 < T:
                _advance_predictor(A, B, AtL, xp, hist[t + lead], innov, xpn)
                if t < 0:
                    innov[:, :] = 0.0
        _end_trial(k, sq, bad, dead, T, rms_out, i0, e_prev)
        for i in range(Mb):
            if dead[i] >= 0:
                yr[:, :, i] = 0.0
    for out in (y_out, u_out, s_out):
        _kill(dead, keep, K, i0, out)


@kernel_jit(nogil=True)
def _direct_block(A, B, C, Bd, dA1, dB1, Ld, Kd1, Kd2, Kd3, elead, qpole, Atau, Phi, AtL, feedback0,
                  r, delays, kappa, dist, gen, genf, kappa_out, K, keep, i0, y_out, u_out, rms_out, work):
    # work: forms.direct_block_work(...)
    p, T = r.shape
    n, m = B.shape
    tau = Phi.shape[0]
    reset = max(tau, 1)
    S, Yw, hist, u_prev, xp_now, xp_prev, e_prev, e_now, kap, dd, dxp, vzero, sq, bad, dead, state, ff = work
    learnt = qpole > 0.0 or elead > 0           # the feed-forward learnt whole before the trial
    Mb = sq.shape[0]
    x, xh, xn, xhn, xp, xpn = S[0], S[1], S[2], S[3], S[4], S[5]
    y, innov = Yw[0], Yw[1]
    for k in range(K):
        _gather(kappa, dist, k, kap, dd, gen, genf, state, kappa_out, i0)
        x[:, :] = 0.0
        xh[:, :] = 0.0
        xp[:, :] = 0.0
        innov[:, :] = 0.0
        hist[:, :, :] = 0.0
        if k > 0 and learnt:
            _direct_feedforward_block(Kd1, Kd2, Kd3, elead, u_prev, xp_prev, e_prev, ff)
            if qpole > 0.0:
                _zero_phase_block(ff, qpole)
        for t in range(-tau, T):
            if t >= 0:
                _measure(C, x, r, t, y, e_now[t], sq, bad)
                _store(keep, k, K, t, i0, y, y_out)
            if t + tau < T:
                j = t + tau
                if tau == 0:
                    _copy(xh, xp)
                elif j % reset == 0:
                    _predict(Atau, Phi, xh, hist, t, xp)
                _copy(xp, xp_now[j])
                u = hist[j]
                if k > 0 and learnt:
                    # u_k(t) = Q(...)(t) + Kd1 x_p,k(t): the learnt feed-forward and the feedback
                    _copy(ff[j], u)
                    _matvec(Kd1, xp, u, True)
                elif k > 0:
                    # Law (60): u_{k+1}(t) = u_k(t) + Kd1 (x_p,k+1(t) - x_p,k(t))
                    #   + Kd2 e_k(t + tau) + Kd3 (e_k(t + tau + 1) - e_k(t + tau)).
                    jn = j + 1 if j + 1 < T else j
                    _copy(u_prev[j], u)
                    for b in range(n):
                        for i in range(Mb):
                            dxp[b, i] = xp[b, i] - xp_prev[j, b, i]
                    _matvec(Kd1, dxp, u, True)
                    for a in range(m):
                        for b in range(p):
                            c2 = Kd2[a, b]
                            c3 = Kd3[a, b]
                            for i in range(Mb):
                                u[a, i] += c2 * e_prev[j, b, i] + c3 * (e_prev[jn, b, i] - e_prev[j, b, i])
                elif feedback0:
                    # trial 0 with the law's feedback term only, u_0(t) = Kd1 x_p,0(t), instead of the
                    # open loop u_0 = 0 (which an unstable uncertain plant does not survive)
                    _matvec(Kd1, xp, u, False)
            jp = _arrival(delays, k, t, tau)
            vp = hist[jp] if 0 <= jp < T else vzero
            if t >= 0:
                _store(keep, k, K, t, i0, vp, u_out)
                _step(A, B, C, Bd, dA1, dB1, Ld, kap[t], x, xh, vp, hist[t], y, dd[t], xn, xhn, innov)
            elif jp >= 0:
                _plant_only(A, B, x, vp, xn)
            if tau > 0 and t + tau + 1 < T:
                _advance_predictor(A, B, AtL, xp, hist[t + tau], innov, xpn)
                if t < 0:
                    innov[:, :] = 0.0
        _copy(hist, u_prev)
        _copy(xp_now, xp_prev)
        _copy(e_now, e_prev)
        _end_trial(k, sq, bad, dead, T, rms_out, i0, e_prev)
        for i in range(Mb):
            if dead[i] >= 0:
                u_prev[:, :, i] = 0.0
                xp_prev[:, :, i] = 0.0
    for out in (y_out, u_out):
        _kill(dead, keep, K, i0, out)
