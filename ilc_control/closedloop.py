"""The nominal inner closed loop as python-control objects.

Two forms, both LTI (nominal, ``Delta = 0``):

* ``"causal"``: the implementable loop of ERRATA B2 on the plant with a true
  input delay. States ``[x; u(t-tau) .. u(t-1); xh]``; inputs
  ``[w; d]`` with ``w(t) = y_r(t + tau)`` (the set-point, read tau samples ahead,
  which is possible because ILC fixes it before the trial); outputs
  ``[y; u(t - tau)]`` (the input as it reaches the plant).
* ``"delay_free"``: the paper's model (11), state ``xi = [xh; e_hat]``, inputs
  ``[y_r; d]``, outputs ``[y; u]``.

The causal form needs to start ``tau`` samples before ``t = 0`` (the pre-trial
commands, ERRATA B3): simulate it from rest on ``t = -tau .. alpha``.
"""

import control as ct
import numpy as np

from ._validation import choice

__all__ = ["inner_closed_loop", "feedback_closed_loop", "time_varying_loop"]


def feedback_closed_loop(process, L, W, Kp, *, tau=None):
    """Causal loop with the law ``u(t) = W w(t) + Kp x_p(t)`` (predicted-state feedback).

    The indirect law is ``W = K1``, ``Kp = K2 - K1 C``; the direct law (60) within
    one trial is ``W = I`` (its feed-forward) and ``Kp = Kd1``.
    """
    A, B, C, Bd = process.A, process.B, process.C, process.Bd
    n, m = B.shape
    p, nd = C.shape[0], Bd.shape[1]
    tau = process.tau if tau is None else tau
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


def inner_closed_loop(process, gains, *, model="causal"):
    """The nominal inner loop (observer, predictor, K1/K2 law) as a ``control.StateSpace``.

    Parameters
    ----------
    process : BatchProcess
    gains : IndirectGains
    model : {"causal", "delay_free"}

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> cl = ilc.inner_closed_loop(proc, ilc.cases.paper_gains(1, "indirect"))
    >>> cl.nstates, cl.ninputs, cl.noutputs
    (8, 2, 2)
    """
    choice("model", model, ("causal", "delay_free"))
    gains.check(process)
    A, B, C, Bd = process.A, process.B, process.C, process.Bd
    L, K1, K2 = gains.L, gains.K1, gains.K2
    if model == "causal":
        return feedback_closed_loop(process, L, K1, K2 - K1 @ C)
    n = A.shape[0]
    nd = Bd.shape[1]
    # (11) with Delta = 0: xi = [xh; e_hat], u = K1 (y_r - C~ xi) + K2 xh.
    Ahat = np.block([[A + B @ K2 - B @ K1 @ C, -B @ K1 @ C + L @ C],
                     [np.zeros((n, n)), A - L @ C]])
    Bhat = np.hstack([np.vstack([B @ K1, np.zeros((n, K1.shape[1]))]),
                      np.vstack([np.zeros((n, nd)), Bd])])
    Ct = np.hstack([C, C])
    Cu = np.hstack([K2 - K1 @ C, -K1 @ C])
    Dhat = np.vstack([np.zeros((C.shape[0], Bhat.shape[1])),
                      np.hstack([K1, np.zeros((K1.shape[0], nd))])])
    p, m = C.shape[0], B.shape[1]
    return ct.ss(Ahat, Bhat, np.vstack([Ct, Cu]), Dhat, process.plant.dt,
                 states=[f"xh[{i}]" for i in range(n)] + [f"eh[{i}]" for i in range(n)],
                 inputs=[f"y_r[{i}]" for i in range(p)] + [f"d[{i}]" for i in range(nd)],
                 outputs=[f"y[{i}]" for i in range(p)] + [f"u[{i}]" for i in range(m)],
                 name="delay-free closed loop (11)")


def time_varying_loop(process, L, Kp, kappa):
    """The causal loop ``u(t) = w(t) + Kp x_p(t)`` on the uncertain plant as a ``control.nlsys``.

    The same loop the compiled kernel runs, written the python-control way (one
    realisation of ``kappa(t)``), so that python-control can check it and a user
    can take it further. The indirect law is ``w = K1 y_r(t + tau)``,
    ``Kp = K2 - K1 C``; the direct law (60) is ``Kp = Kd1`` with the feed-forward
    of :meth:`DirectILCLoop.closed_loop`.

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
