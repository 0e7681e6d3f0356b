"""The set-point learnt per delay inside the indirect kernels (``ILCLoop.run(..., learn_per_delay=True)``).

Between two trials, for the delay the last one ran (:mod:`ilc_control.sim.perdelay` says which, and with
which weight): its target ``e + G_d v`` (the error with what the set-point did on the model removed) is
averaged into that delay's mean; then the set-point is the least-squares fit of every mean seen, one
precomputed matrix ``F`` (zero on the delays not seen yet and on ``t = 0``, which no set-point reaches).
A realisation whose fit is not finite keeps the law's own update (fail safe). Row ``t p + a`` of a
stacked profile is sample ``t``, channel ``a``, as :func:`~ilc_control.laws.phases.setpoint_map`
stacks it.
"""

import numpy as np

from ._jit import kernel_jit

__all__: list[str] = []     # the kernels import these by name


@kernel_jit(nogil=True)
def _target_block(Gd, e, yr, tg, w, tmp):
    # tg <- tg + w (e + G_d v - tg) for a block: e, yr (T, p, Mb), tg, tmp (T p, Mb)
    T, p, Mb = yr.shape
    Tp = T * p
    for row in range(Tp):
        for i in range(Mb):
            tmp[row, i] = e[row // p, row % p, i]
    for row in range(Tp):
        for col in range(Tp):
            g = Gd[row, col]
            if g != 0.0:
                tc, ac = col // p, col % p
                for i in range(Mb):
                    tmp[row, i] += g * yr[tc, ac, i]
    for row in range(Tp):
        for i in range(Mb):
            tg[row, i] += w * (tmp[row, i] - tg[row, i])


@kernel_jit(nogil=True)
def _fit_block(F, tg, yr, tmp):
    # yr <- F (every delay's mean), where finite: tg (slots, T p, Mb)
    nsl, Tp, Mb = tg.shape
    p = yr.shape[1]
    for row in range(Tp):
        for i in range(Mb):
            tmp[row, i] = 0.0
    for row in range(Tp):
        for s in range(nsl):
            for col in range(Tp):
                f = F[row, s * Tp + col]
                if f != 0.0:
                    for i in range(Mb):
                        tmp[row, i] += f * tg[s, col, i]
    for i in range(Mb):
        finite = True
        for row in range(Tp):
            if not np.isfinite(tmp[row, i]):
                finite = False
        if finite:
            for row in range(Tp):
                yr[row // p, row % p, i] = tmp[row, i]


@kernel_jit(nogil=True)
def _target_serial(Gd, e, yr, tg, w, tmp):
    # one realisation: e, yr (T, p), tg, tmp (T p,)
    T, p = yr.shape
    Tp = T * p
    for row in range(Tp):
        s = e[row // p, row % p]
        for col in range(Tp):
            s += Gd[row, col] * yr[col // p, col % p]
        tmp[row] = s
    for row in range(Tp):
        tg[row] += w * (tmp[row] - tg[row])


@kernel_jit(nogil=True)
def _fit_serial(F, tg, yr, tmp):
    # one realisation: tg (slots, T p), yr (T, p), tmp (T p,)
    nsl, Tp = tg.shape
    p = yr.shape[1]
    finite = True
    for row in range(Tp):
        s = 0.0
        for j in range(nsl):
            for col in range(Tp):
                s += F[row, j * Tp + col] * tg[j, col]
        tmp[row] = s
        if not np.isfinite(s):
            finite = False
    if finite:
        for row in range(Tp):
            yr[row // p, row % p] = tmp[row]
