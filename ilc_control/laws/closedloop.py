"""The causal loop on the uncertain plant for one realisation of ``kappa(t)``, as a ``ct.nlsys``.

Written the python-control way, step by step with numpy, for any law of the form
``u(t) = w(t) + Kp x_p(t)`` (observer, tau-step predictor, predicted-state feedback): the
tests and benchmarks check the compiled kernel and the certificates' matrices against it.
The LTI closed loops themselves are built in :mod:`ilc_control.laws.causal`.
"""

from __future__ import annotations

from typing import Any

import control as ct
import numpy as np


__all__ = ["time_varying_loop"]


def time_varying_loop(process: Any, L: np.ndarray, Kp: np.ndarray, kappa: np.ndarray) -> ct.NonlinearIOSystem:
    """The causal loop ``u(t) = w(t) + Kp x_p(t)`` on the uncertain plant as a ``control.nlsys``.

    The same loop the compiled kernel runs, written the python-control way (one
    realisation of ``kappa(t)``), so that python-control can check it and a user
    can take it further. The indirect law is ``w = K1 y_r(t + tau)``,
    ``Kp = K2 - K1 C``; the direct law (60) is ``Kp = Kd1`` with the feed-forward
    of :meth:`ilc_control.DirectLaw.closed_loop`.

    Time runs from the first pre-trial command: simulation time ``s = t + tau``.
    State ``[x; u(t - tau) .. u(t - 1); xh]``; inputs ``[w; d]``; outputs
    ``[y; u(t - tau); x_p]`` (the prediction the command at ``s`` uses).
    ``kappa[t]`` is used at plant time ``t = s - tau`` (0 outside the trial).
    """
    A, B, C, Bd = process.A, process.B, process.C, process.Bd
    L = np.asarray(L, dtype=float)
    Kp = np.asarray(Kp, dtype=float)
    kappa = np.asarray(kappa, dtype=float)
    n, m = B.shape
    tau = process.tau
    p, nd = C.shape[0], Bd.shape[1]
    Atau = np.linalg.matrix_power(A, tau)
    Phi = [np.linalg.matrix_power(A, tau - 1 - j) @ B for j in range(tau)]
    if process.uncertainty is None:
        dA1, dB1 = np.zeros((n, n)), np.zeros((n, m))
    else:
        dA1, dB1 = process.uncertainty.dA_unit, process.uncertainty.dB_unit

    def split(z):
        return z[:n], z[n:n + tau * m].reshape(tau, m), z[n + tau * m:]

    def predict(xh, reg):
        return Atau @ xh + sum((Phi[j] @ reg[j] for j in range(tau)), np.zeros(n))

    def update(s, z, inp, params):
        x, reg, xh = split(z)
        w, d = inp[:m], inp[m:]
        t = int(round(s)) - tau
        u = w + Kp @ predict(xh, reg)
        applied = reg[0] if tau > 0 else u
        k = kappa[t] if 0 <= t < kappa.size else 0.0
        x_next = (A + k * dA1) @ x + (B + k * dB1) @ applied + Bd @ d
        xh_next = A @ xh + B @ applied + L @ (C @ x - C @ xh)
        reg_next = np.vstack([reg[1:], u[None, :]]) if tau > 0 else reg
        return np.concatenate([x_next, reg_next.ravel(), xh_next])

    def output(s, z, inp, params):
        x, reg, xh = split(z)
        xp = predict(xh, reg)
        applied = reg[0] if tau > 0 else inp[:m] + Kp @ xp
        return np.concatenate([C @ x, applied, xp])

    return ct.nlsys(update, output, inputs=m + nd, outputs=p + m + n,
                    states=2 * n + tau * m, dt=process.plant.dt, name="time-varying causal loop")
