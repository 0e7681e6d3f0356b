"""The serial kernels: the same loops as :mod:`ilc_control.sim.kernel`, one realisation at a time.

For a few realisations the block kernels' vector lines are a few elements long and each
pays its set-up, a large share of the time for one realisation. Here every vector of one
realisation is a row of a small 2-D array, passed with its row index (no view is made inside the
time loop), and every line is a scalar sum. Same arguments, same outputs and the same overflow
rule as the block kernels, and the same operations in the same order, but for one thing: a zero
coefficient is multiplied here, where the block kernels skip its whole line (a branch per
coefficient was measured at a quarter of a single run). Adding ``0 * v`` to a sum leaves
it unchanged while ``v`` is finite, so the two kernels give equal numbers (a test compares them
with ``==``); they could differ only after a value has overflowed to infinity, where ``0 * inf``
is NaN, in a trial the overflow rule already marks (its later trials are NaN in both).

Why no reference counting (``_nrt=False``, see :mod:`ilc_control.sim._jit`) and the work arrays
passed in: numba counts the references of every array an expression or a call touches, with an
atomic instruction; in a single run that was measured at half of the kernel's time (perf:
``NRT_incref``/``NRT_decref``). The helpers that run every sample are inlined by LLVM
(``forceinline``; inlining had been slower while the reference counts were there): together a third
of the kernel time of a single run. Numba's own inlining (``inline="always"``) gave the same speed
for seconds more of cold compile: it types the helper again at every call site. The figures behind
these choices: benchmarks/RESULTS.md, "Behind the code's choices".
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel_jit
from .kernel import OVERFLOW, _copy
from .learnfilter import _direct_feedforward, _zero_phase_serial
from .perdelay_kernel import _fit_serial, _target_serial

__all__ = ["SERIAL_BELOW"]

#: runs of fewer realisations than this use the serial kernels: the crossover where a block became
#: faster, for both laws (measured: benchmarks/RESULTS.md, 'Behind the code's choices')
SERIAL_BELOW = 7

@kernel_jit()
def _zero(a):
    # a[...] = 0 without a slice assignment (whose broadcasting error message alone is seconds of compile)
    b = a.reshape(a.size)
    for i in range(b.shape[0]):
        b[i] = 0.0


@kernel_jit(forceinline=True)
def _names(n):
    # The rows of the state work array S (x, xh, x_p, two scratch rows; n wide), of the output
    # work array Yw (y, innovation; p wide), and False / True, as run-time values: numba compiles
    # a callee once for every distinct *literal* argument (several copies of
    # _mv and _plant_step, a third of the serial kernels' cold compile), once for run-time ones.
    # (made from the argument: constants returned would stay literal)
    z = n - n
    return z + X, z + XH, z + XP, z + TMP, z + XN, z + Y, z + INNOV, z > 0, z == 0


# rows of S and Yw, for indexing (calls take the run-time copies from _names(S.shape[0]))
X, XH, XP, TMP, XN = 0, 1, 2, 3, 4
Y, INNOV = 0, 1


@kernel_jit(forceinline=True)
def _mv(Mat, V, j, O, o, add):
    # O[o] (+)= Mat V[j] in kernel._matvec's order of operations (zero coefficients multiplied,
    # not skipped: see the module's text).
    # Every vector is a row of a 2-D array passed with its index: a view per call, with its
    # reference counting, was measured at a third of the time per sample.
    for a in range(Mat.shape[0]):
        s = O[o, a] if add else 0.0
        for b in range(Mat.shape[1]):
            s += Mat[a, b] * V[j, b]
        O[o, a] = s


# inlined, as every helper that runs every sample: it has 17 arguments, and their passing was a
# quarter of a single run (with reference counting).
@kernel_jit(forceinline=True)
def _plant_step(A, B, Bd, dA1, dB1, L, C, kap, dist, di, dk, ts, with_d, S, V, j, Vo, jo, Yw):
    # kernel._step for one realisation, operation for operation: innov = y - C xh;
    # x <- A x + B v + Bd d + kap dA1 x + kap dB1 v; xh <- A xh + B vo + L innov; v = V[j], vo = Vo[jo]
    # (the same row but on a plant whose delay is not the law's).
    # Before the trial (with_d False) d is 0, as the block kernel's zero disturbance. The products
    # are written out rather than calls of _mv, so that each row's sum stays in a register: with
    # the calls (inlined, the same bits) a single run measured 6-7 % slower.
    n = S.shape[1]
    for c in range(Yw.shape[1]):
        s = 0.0
        for b in range(n):
            s += C[c, b] * S[XH, b]
        Yw[INNOV, c] = Yw[Y, c] - s
    for a in range(n):
        s = 0.0
        for b in range(n):
            s += A[a, b] * S[X, b]
        for b in range(V.shape[1]):
            s += B[a, b] * V[j, b]
        for b in range(Bd.shape[1]):
            s += Bd[a, b] * (dist[di, dk, b, ts] if with_d else 0.0)
        for b in range(n):
            s += kap * dA1[a, b] * S[X, b]
        for b in range(V.shape[1]):
            s += kap * dB1[a, b] * V[j, b]
        S[XN, a] = s
    for a in range(n):
        h = 0.0
        for b in range(n):
            h += A[a, b] * S[XH, b]
        for b in range(Vo.shape[1]):
            h += B[a, b] * Vo[jo, b]
        for b in range(Yw.shape[1]):
            h += L[a, b] * Yw[INNOV, b]
        S[TMP, a] = h
    for a in range(n):
        S[X, a] = S[XN, a]
        S[XH, a] = S[TMP, a]


@kernel_jit(forceinline=True)
def _plant_only(A, B, S, V, j):
    # kernel._plant_only for one realisation: x <- A x + B V[j] (before the trial, on a plant of a
    # shorter delay than the law's)
    n = S.shape[1]
    for a in range(n):
        s = 0.0
        for b in range(n):
            s += A[a, b] * S[X, b]
        for b in range(V.shape[1]):
            s += B[a, b] * V[j, b]
        S[XN, a] = s
    for a in range(n):
        S[X, a] = S[XN, a]


@kernel_jit(forceinline=True)
def _arrival(delays, k, t, lead):
    # kernel._arrival: the hist index of the command reaching the plant at t
    row = min(k, delays.shape[0] - 1)
    return t - delays[row, min(max(t, 0), delays.shape[1] - 1)] + lead


@kernel_jit()
def _predict(Atau, Phi, S, hist, t):
    # x_p from its definition; u(t - tau + j) is hist[t + j], commands before -tau are 0
    _, xh_, xp_, _, _, _, _, no, _ = _names(S.shape[0])
    _mv(Atau, S, xh_, S, xp_, no)
    for j in range(Phi.shape[0]):
        if t + j >= 0:
            for a in range(Phi.shape[1]):
                s = S[XP, a]
                for b in range(Phi.shape[2]):
                    s += Phi[j, a, b] * hist[t + j, b]
                S[XP, a] = s


@kernel_jit(forceinline=True)
def _advance(A, B, AtL, S, hist, j, Yw):
    # x_p <- A x_p + B u + A^tau L innov, u = hist[j]
    _, _, xp_, tmp_, _, _, in_, no, yes = _names(S.shape[0])
    _mv(A, S, xp_, S, tmp_, no)
    _mv(B, hist, j, S, tmp_, yes)
    _mv(AtL, Yw, in_, S, tmp_, yes)
    for a in range(S.shape[1]):
        S[XP, a] = S[TMP, a]


@kernel_jit(forceinline=True)
def _measure(C, S, r, t, Yw, E, sq):
    # y = C x, E[t] = r(t) - y, sq[0] += e^2 for t >= 1 (channel by channel, as the block kernel);
    # returns whether an output overflowed
    bad = False
    for c in range(C.shape[0]):
        s = 0.0
        for b in range(C.shape[1]):
            s += C[c, b] * S[X, b]
        Yw[Y, c] = s
        err = r[c, t] - s
        E[t, c] = err
        if t >= 1:
            sq[0] += err * err
        if not np.abs(s) <= OVERFLOW:      # NaN fails the comparison too
            bad = True
    return bad


@kernel_jit(forceinline=True)
def _keep(keep, k, K, t, col, V, j, out):
    # out[trial kept, :, t, col] = V[j]
    if keep == 2 or (keep == 1 and k == K - 1):
        kk = k if keep == 2 else 0
        for c in range(V.shape[1]):
            out[kk, c, t, col] = V[j, c]


@kernel_jit()
def _after_overflow(keep, K, k_dead, col, out):
    # NaN for the signals kept of the trials after the overflow of trial k_dead
    if keep == 0:
        return
    first = k_dead + 1 if keep == 2 else (0 if k_dead < K - 1 else out.shape[0])
    for k in range(first, out.shape[0]):
        for c in range(out.shape[1]):
            for t in range(out.shape[2]):
                out[k, c, t, col] = np.nan


@kernel_jit(nogil=True)
def _indirect_serial(A, B, C, Bd, dA1, dB1, L, K1, K2, G, K3, K4, elead, qpole, Atau, Phi, AtL, measured, lead, start,
                     r, delays, pdG, pdF, pdslot, pdw, pdfit, pdtg, pdtmp, kappa, dist, K, keep, i0, y_out, u_out,
                     s_out, rms_out, work):
    # The same loop as kernel._indirect_block (see its comments), one realisation after another.
    # work: forms.indirect_serial_work(...) (zeros)
    Mb = max(kappa.shape[0], dist.shape[0])
    p, T = r.shape
    n, m = B.shape
    tau = Phi.shape[0]
    reset = max(tau, 1)
    S, Yw, Z, sq, hist, yr, e = work
    x_, _, xp_, _, _, y_, _, no, yes = _names(S.shape[0])
    for i in range(Mb):
        ki, di = min(i, kappa.shape[0] - 1), min(i, dist.shape[0] - 1)
        col = i0 + i
        _zero(yr)
        _zero(e)
        _zero(pdtg)
        dead = -1 + 0 * K     # an int variable, not the literal -1 (one compiled signature less)
        for k in range(K):
            if dead >= 0:
                rms_out[col, k] = np.nan
                continue
            if k > 0:
                ps = pdslot[k - 1]
                if ps >= 0:
                    _target_serial(pdG[ps], e, yr, pdtg[ps], pdw[k - 1], pdtmp)
                for t in range(T):
                    ta = min(t + elead, T - 1)
                    tn = min(t + elead + 1, T - 1)
                    for a in range(p):
                        s = yr[t, a]
                        for b in range(p):
                            s += K3[a, b] * e[ta, b] + K4[a, b] * (e[tn, b] - e[ta, b])
                        yr[t, a] = s
                if qpole > 0.0:
                    _zero_phase_serial(yr, qpole)
                if ps >= 0:
                    _fit_serial(pdF[pdfit[k - 1]], pdtg, yr, pdtmp)
            kk, dk = min(k, kappa.shape[1] - 1), min(k, dist.shape[1] - 1)
            _zero(S)
            _zero(Yw)
            _zero(hist)
            sq[0] = 0.0
            bad = False
            for t in range(-lead, T):
                if t >= start and t >= 0:
                    bad = _measure(C, S, r, t, Yw, e, sq) or bad
                    _keep(keep, k, K, t, col, Yw, y_, y_out)
                    _keep(keep, k, K, t, col, yr, t, s_out)
                elif t >= start:
                    _mv(C, S, x_, Yw, y_, no)
                if t + lead < T:
                    jc = t + lead
                    if tau == 0:
                        for a in range(n):
                            S[XP, a] = S[XH, a]
                    elif jc % reset == 0:
                        _predict(Atau, Phi, S, hist, jc - tau)
                    _mv(K1, yr, jc, hist, jc, no)
                    if measured:
                        for a in range(m):
                            for b in range(p):
                                hist[jc, a] -= K1[a, b] * Yw[Y, b]
                        _mv(K2, S, xp_, hist, jc, yes)
                    else:
                        _mv(G, S, xp_, hist, jc, yes)
                jp = _arrival(delays, k, t, lead)
                P, jpv = (hist, jp) if 0 <= jp < T else (Z, 0 * jp)
                if t >= start:
                    j = t - tau + lead
                    if t >= 0:
                        if start == 0:
                            _keep(keep, k, K, t, col, P, jpv, u_out)
                        else:
                            _keep(keep, k, K, t, col, hist, t, u_out)
                    # before the trial (augmented plant): at rest, no disturbance, kappa irrelevant
                    ts = max(t, 0)
                    kap = kappa[ki, kk, ts] if t >= 0 else 0.0
                    V, jv = (hist, j) if j < T else (Z, 0 * j)
                    _plant_step(A, B, Bd, dA1, dB1, L, C, kap, dist, di, dk, ts, t >= 0, S, P, jpv, V, jv, Yw)
                elif jp >= 0:
                    _plant_only(A, B, S, P, jpv)
                if tau > 0 and t + lead + 1 < T:
                    _advance(A, B, AtL, S, hist, t + lead, Yw)
                    if t < 0:
                        for c in range(p):
                            Yw[INNOV, c] = 0.0
            rms_out[col, k] = np.sqrt(sq[0] / (T - 1))
            if bad:
                dead = k
        if dead >= 0:
            for out in (y_out, u_out, s_out):
                _after_overflow(keep, K, dead, col, out)


@kernel_jit(nogil=True)
def _direct_serial(A, B, C, Bd, dA1, dB1, Ld, Kd1, Kd2, Kd3, elead, qpole, Atau, Phi, AtL, feedback0,
                   r, delays, kappa, dist, K, keep, i0, y_out, u_out, rms_out, work):
    # The same loop as kernel._direct_block (see its comments), one realisation after another.
    # work: forms.direct_serial_work(...) (zeros)
    Mb = max(kappa.shape[0], dist.shape[0])
    p, T = r.shape
    n, m = B.shape
    tau = Phi.shape[0]
    reset = max(tau, 1)
    S, Yw, sq, hist, u_prev, xp_now, xp_prev, e_now, e_prev, Z, ff = work
    learnt = qpole > 0.0 or elead > 0           # the feed-forward learnt whole before the trial
    x_, _, xp_, _, _, y_, _, no, yes = _names(S.shape[0])
    for i in range(Mb):
        ki, di = min(i, kappa.shape[0] - 1), min(i, dist.shape[0] - 1)
        col = i0 + i
        dead = -1 + 0 * K
        for k in range(K):
            if dead >= 0:
                rms_out[col, k] = np.nan
                continue
            kk, dk = min(k, kappa.shape[1] - 1), min(k, dist.shape[1] - 1)
            _zero(S)
            _zero(Yw)
            _zero(hist)
            sq[0] = 0.0
            bad = False
            if k > 0 and learnt:
                _direct_feedforward(Kd1, Kd2, Kd3, elead, u_prev, xp_prev, e_prev, ff)
                if qpole > 0.0:
                    _zero_phase_serial(ff, qpole)
            for t in range(-tau, T):
                if t >= 0:
                    bad = _measure(C, S, r, t, Yw, e_now, sq) or bad
                    _keep(keep, k, K, t, col, Yw, y_, y_out)
                if t + tau < T:
                    j = t + tau
                    if tau == 0:
                        for a in range(n):
                            S[XP, a] = S[XH, a]
                    elif j % reset == 0:
                        _predict(Atau, Phi, S, hist, t)
                    for a in range(n):
                        xp_now[j, a] = S[XP, a]
                    if k > 0 and learnt:
                        # u_k(t) = Q(...)(t) + Kd1 x_p,k(t): the learnt feed-forward and the feedback
                        for a in range(m):
                            s = ff[j, a]
                            for b in range(n):
                                s += Kd1[a, b] * S[XP, b]
                            hist[j, a] = s
                    elif k > 0:
                        jn = j + 1 if j + 1 < T else j
                        for a in range(m):
                            s = u_prev[j, a]
                            for b in range(n):
                                s += Kd1[a, b] * (S[XP, b] - xp_prev[j, b])
                            for b in range(p):
                                s += Kd2[a, b] * e_prev[j, b] + Kd3[a, b] * (e_prev[jn, b] - e_prev[j, b])
                            hist[j, a] = s
                    elif feedback0:
                        _mv(Kd1, S, xp_, hist, j, no)
                jp = _arrival(delays, k, t, tau)
                P, jpv = (hist, jp) if 0 <= jp < T else (Z, 0 * jp)
                if t >= 0:
                    _keep(keep, k, K, t, col, P, jpv, u_out)
                    _plant_step(A, B, Bd, dA1, dB1, Ld, C, kappa[ki, kk, t], dist, di, dk, t, yes, S, P, jpv, hist, t,
                                Yw)
                elif jp >= 0:
                    _plant_only(A, B, S, P, jpv)
                if tau > 0 and t + tau + 1 < T:
                    _advance(A, B, AtL, S, hist, t + tau, Yw)
                    if t < 0:
                        for c in range(p):
                            Yw[INNOV, c] = 0.0
            _copy(hist, u_prev)
            _copy(xp_now, xp_prev)
            _copy(e_now, e_prev)
            rms_out[col, k] = np.sqrt(sq[0] / (T - 1))
            if bad:
                dead = k
        if dead >= 0:
            for out in (y_out, u_out):
                _after_overflow(keep, K, dead, col, out)
