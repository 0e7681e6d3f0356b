"""The loops within one trial as python-control objects, for any law of the form
``u(t) = W w(t) + Kp x_p(t)`` (observer, tau-step predictor, predicted-state feedback).

The indirect law is ``W = K1``, ``w = y_r``, ``Kp = K2 - K1 C``; the direct law (60) within
one trial is ``W = I`` (``w`` its feed-forward) and ``Kp = Kd1``. The laws
(:mod:`ilc_control.laws.indirect`, :mod:`ilc_control.laws.direct`) call these builders;
nothing else does.

* :func:`causal_loop`: the implementable loop of ERRATA B2 on the plant with a true
  input delay, nominal. States ``[x; u(t-tau) .. u(t-1); xh]``; inputs ``[w; d]`` with
  ``w(t)`` the feed-forward of the command issued at ``t`` (for the indirect law the
  set-point ``y_r(t + tau)``, known because ILC fixes it before the trial); outputs
  ``[y; u(t - tau)]`` (the input as it reaches the plant). It starts ``tau`` samples
  before ``t = 0`` (the pre-trial commands, ERRATA B3): simulate it from rest on
  ``t = -tau .. alpha``.
* :func:`delay_free_loop`: the paper's delay-free models (11) / (61), nominal, state
  ``xi = [xh; x - xh]``, inputs ``[w; d]``, outputs ``[y; u]``.
* :func:`time_varying_loop`: the causal loop on the uncertain plant, one realisation of
  ``kappa(t)``, as a ``ct.nlsys``.
"""

from __future__ import annotations

from typing import Any

import control as ct
import numpy as np

from .composite import Composite

__all__ = ["causal_loop", "delay_free_loop", "time_varying_loop"]


def causal_loop(process: Any, L: np.ndarray, W: np.ndarray, Kp: np.ndarray) -> ct.StateSpace:
    """The nominal causal loop with the law ``u(t) = W w(t) + Kp x_p(t)``."""
    A, B, C, Bd = process.A, process.B, process.C, process.Bd
    n, m = B.shape
    p, nd = C.shape[0], Bd.shape[1]
    tau = process.tau
    W = np.asarray(W, dtype=float)
    Kp = np.asarray(Kp, dtype=float)
    nw = W.shape[1]
    Ap = [np.linalg.matrix_power(A, k) for k in range(tau + 1)]
    N = 2 * n + tau * m
    ix, ir, ih = slice(0, n), slice(n, n + tau * m), slice(n + tau * m, N)
    # u(t) = W w + Kp (A^tau xh + sum_j A^(tau-1-j) B reg_j)
    Ku = np.zeros((m, N))
    Ku[:, ih] = Kp @ Ap[tau]
    for j in range(tau):
        Ku[:, n + j * m:n + (j + 1) * m] = Kp @ Ap[tau - 1 - j] @ B
    Aa = np.zeros((N, N))
    Ba = np.zeros((N, nw + nd))
    if tau == 0:
        # The command reaches the plant at once.
        Aa[ix, ix] = A
        Aa[ix, :] += B @ Ku
        Aa[ih, ih] = A - L @ C
        Aa[ih, ix] = L @ C
        Aa[ih, :] += B @ Ku
        Ba[ix, :nw] = B @ W
        Ba[ih, :nw] = B @ W
        Cv = Ku
        Dv = np.hstack([W, np.zeros((m, nd))])
    else:
        applied = np.zeros((m, N))
        applied[:, n:n + m] = np.eye(m)          # u(t - tau), the oldest entry
        Aa[ix, ix] = A
        Aa[ix, :] += B @ applied
        Aa[n:n + (tau - 1) * m, n + m:n + tau * m] = np.eye((tau - 1) * m)
        Aa[n + (tau - 1) * m:n + tau * m, :] = Ku  # the new command enters the register
        Ba[n + (tau - 1) * m:n + tau * m, :nw] = W
        Aa[ih, ih] = A - L @ C
        Aa[ih, ix] = L @ C
        Aa[ih, :] += B @ applied
        Cv = applied
        Dv = np.zeros((m, nw + nd))
    Ba[ix, nw:] = Bd
    Cy = np.zeros((p, N))
    Cy[:, ix] = C
    Ca = np.vstack([Cy, Cv])
    Da = np.vstack([np.zeros((p, nw + nd)), Dv])
    states = ([f"x[{i}]" for i in range(n)]
              + [f"u(t-{tau - j})[{c}]" for j in range(tau) for c in range(m)]
              + [f"xh[{i}]" for i in range(n)])
    return ct.ss(Aa, Ba, Ca, Da, process.plant.dt, states=states,
                 inputs=[f"w[{i}]" for i in range(nw)] + [f"d[{i}]" for i in range(nd)],
                 outputs=[f"y[{i}]" for i in range(p)] + [f"u[{i}]" for i in range(m)],
                 name="causal closed loop")


def delay_free_loop(process: Any, Ktilde: np.ndarray, Ltilde: np.ndarray, W: np.ndarray, *,
                    name: str, w_name: str = "w") -> ct.StateSpace:
    """The nominal delay-free model: ``xi(t+1) = (A1 + B1 K~ + L~) xi + B1 W w + Bd_hat d``.

    ``u = K~ xi + W w``, ``y = C~ xi`` with ``xi = [xh; x - xh]``: (11) for the indirect law
    (``W = K1``, ``w = y_r``), (61) within one trial for the direct law (``W = I``).
    """
    c = Composite.of(process, 0.0)
    nw = W.shape[1]
    Bhat = np.hstack([c.B1 @ W, c.Bdh])
    Dhat = np.vstack([np.zeros((c.p, nw + c.nd)), np.hstack([W, np.zeros((c.m, c.nd))])])
    return ct.ss(c.closed_loop_A(Ktilde, Ltilde), Bhat, np.vstack([c.Ct, Ktilde]), Dhat, process.plant.dt,
                 states=[f"xh[{i}]" for i in range(c.n)] + [f"eh[{i}]" for i in range(c.n)],
                 inputs=[f"{w_name}[{i}]" for i in range(nw)] + [f"d[{i}]" for i in range(c.nd)],
                 outputs=[f"y[{i}]" for i in range(c.p)] + [f"u[{i}]" for i in range(c.m)],
                 name=name)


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
