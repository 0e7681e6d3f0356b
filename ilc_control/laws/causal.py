"""The loop that runs, with the true input delay and the uncertainty, as matrices for certificates.

Every law is a plant (its tau-sample input delay, the uncertainty (4)) in feedback with a :class:`Controller`,
which measures ``y_m = [y; r]`` (the output and the register ``r = [u(t-tau); ..; u(t-1)]`` of the commands
it issued) and the set-point input ``w``, and issues the command ``u(t)``.

Two exact realisations of the same loop, with ``[dA dB] = D Delta [Fa Fb]`` for a full
``Delta`` (time-varying, ``||Delta|| <= radius``), are built from it:

* :func:`delay_free_uncertain`: the paper's delay-free models (11) / (61), state ``[xh; x - xh]``.
* :func:`natural_loop`: the states that exist, ``[x; r; controller state]``, time ``t``.
  The input ``w(t)`` is what the command issued at ``t`` reads (for the indirect law the
  set-point ``y_r(t + tau)``). Used for robust stability and the H-infinity level d -> y.
* :func:`plant_time_loop`: the same loop seen at plant time: the controller's state and
  its measurements taken ``tau`` samples back, so that the input at time ``t`` is the
  set-point ``y_r(t)`` that the plant feels at ``t``. The delay moves from the input into
  the measurement channel (registers of the last ``tau`` outputs and applied inputs). The
  learning laws update ``y_r(t)`` from ``e_k(t)`` and ``e_k(t + 1)``: in this frame the
  trial-to-trial dynamics are a repetitive process of the paper's form (28), exact for a
  Delta repeated on every trial. Both have ``x(t+1) = A x + B v + D Delta (Fa x + Fb v) + Bd d``,
  ``v = u(t - tau)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from .._validation import as_int
from .labels import applied_label

__all__ = ["Controller", "UncertainLoop", "natural_loop", "plant_time_loop", "predictor_controller", "augmented_controller",
           "uncertainty_of", "observable_part", "controller_delay", "plant_delay", "learning_loop"]


@dataclass(frozen=True)
class Controller:
    """``c(t+1) = Ac c + By y_m + Bw w``, ``u(t) = Cc c + Dy y_m + Dw w``, with ``y_m = [y; r]``."""

    Ac: np.ndarray
    By: np.ndarray
    Bw: np.ndarray
    Cc: np.ndarray
    Dy: np.ndarray
    Dw: np.ndarray


@dataclass(frozen=True)
class UncertainLoop:
    """``z(t+1) = (A + D0 Delta F) z + (Bw + D0 Delta G) w + Bd d``, ``y = C z``.

    ``D0`` is the unscaled uncertainty input (``||Delta|| <= radius`` is applied by the analyses);
    ``v = Cv z + Dv w`` is the input as it reaches the plant, ``u(t - tau)``."""

    A: np.ndarray
    Bw: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    D0: np.ndarray
    F: np.ndarray
    G: np.ndarray
    Cv: np.ndarray
    Dv: np.ndarray
    dt: Any = 1
    name: str = ""
    states: tuple[str, ...] = ()
    w_name: str = "w"
    v_name: str = "u"       # the label of v (ilc_control.laws.labels)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def A_at(self, Delta: np.ndarray | float) -> np.ndarray:
        """``A + D0 Delta F`` for a matrix Delta, or ``Delta = kappa I`` for a scalar."""
        return self.A + self.D0 @ _delta(Delta, self.D0.shape[1]) @ self.F

    def Bw_at(self, Delta: np.ndarray | float) -> np.ndarray:
        return self.Bw + self.D0 @ _delta(Delta, self.D0.shape[1]) @ self.G

    def statespace(self, Delta: np.ndarray | float = 0.0, *, with_input: bool = False) -> ct.StateSpace:
        """The loop at a constant Delta, inputs ``[w; d]``, output ``y`` (and ``v`` with ``with_input``)."""
        B = np.hstack([self.Bw_at(Delta), self.Bd])
        nw, nd, p = self.Bw.shape[1], self.Bd.shape[1], self.C.shape[0]
        C, D = self.C, np.zeros((p, nw + nd))
        outputs = [f"y[{i}]" for i in range(p)]
        if with_input:
            m = self.Cv.shape[0]
            C = np.vstack([C, self.Cv])
            D = np.vstack([D, np.hstack([self.Dv, np.zeros((m, nd))])])
            outputs += [f"{self.v_name}[{i}]" for i in range(m)]
        return ct.ss(self.A_at(Delta), B, C, D, self.dt, name=self.name, outputs=outputs,
                     inputs=[f"{self.w_name}[{i}]" for i in range(nw)] + [f"d[{i}]" for i in range(nd)],
                     **({"states": list(self.states)} if self.states else {}))


def _delta(Delta: np.ndarray | float, q: int) -> np.ndarray:
    return float(Delta) * np.eye(q) if np.ndim(Delta) == 0 else np.asarray(Delta, dtype=float)


def uncertainty_of(process: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(D, Fa, Fb)`` of the process, zero matrices for a nominal one."""
    n, m = process.B.shape
    if process.uncertainty is None:
        return np.zeros((n, 1)), np.zeros((1, n)), np.zeros((1, m))
    u = process.uncertainty
    return u.D, u.Fa, u.Fb


def predictor_controller(process: Any, L: np.ndarray, W: np.ndarray, Kp: np.ndarray,
                         tau: int | None = None) -> Controller:
    """Observer of x driven by the delayed input, tau-step predictor, ``u = W w + Kp x_p`` (ERRATA B2).

    ``tau``: the delay the controller is built for (default the process's nominal one)."""
    A, B, C = process.A, process.B, process.C
    n, m = B.shape
    p = C.shape[0]
    tau = process.tau if tau is None else tau
    if tau == 0:
        # the command reaches the plant at once: the observer sees u(t) = W w + Kp xh
        return Controller(Ac=A - L @ C + B @ Kp, By=L, Bw=B @ W, Cc=Kp, Dy=np.zeros((m, p)), Dw=W)
    By = np.zeros((n, p + tau * m))
    By[:, :p] = L
    By[:, p:p + m] = B                              # xh(t+1) = A xh + B u(t - tau) + L (y - C xh)
    Dy = np.zeros((m, p + tau * m))
    power = np.eye(n)
    for j in range(tau - 1, -1, -1):                # x_p = A^tau xh + sum_j A^(tau-1-j) B r_j
        Dy[:, p + j * m:p + (j + 1) * m] = Kp @ power @ B
        power = power @ A
    return Controller(Ac=A - L @ C, By=By, Bw=np.zeros((n, W.shape[1])), Cc=Kp @ power, Dy=Dy, Dw=W)


def augmented_controller(process: Any, L: np.ndarray, K1: np.ndarray, K2: np.ndarray,
                         tau: int | None = None) -> Controller:
    """Observer of the augmented state ``[x; r]``, ``u = K1 (w - y) + K2 xh_a``: no predictor needed.

    ``tau``: the delay the observer's model has (default the process's nominal one)."""
    tau = process.tau if tau is None else tau
    Aa, Ba, Ca = _augmented(process, tau)
    m, p = K1.shape
    N = Aa.shape[0]
    By = np.zeros((N, p + tau * m))
    By[:, :p] = L - Ba @ K1
    Dy = np.zeros((m, p + tau * m))
    Dy[:, :p] = -K1
    return Controller(Ac=Aa - L @ Ca + Ba @ K2, By=By, Bw=Ba @ K1, Cc=K2, Dy=Dy, Dw=K1)


def _augmented(process: Any, tau: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The delayed plant's state ``[x; r]``: ``(A_a, B_a, C_a)`` (the plant itself at tau = 0)."""
    A, B, C = process.A, process.B, process.C
    n, m = B.shape
    tau = process.tau if tau is None else tau
    N = n + tau * m
    if tau == 0:
        return A, B, C
    Aa = np.zeros((N, N))
    Aa[:n, :n] = A
    Aa[:n, n:n + m] = B
    Aa[n:N - m, n + m:] = np.eye((tau - 1) * m)
    Ba = np.zeros((N, m))
    Ba[N - m:] = np.eye(m)
    return Aa, Ba, np.hstack([C, np.zeros((C.shape[0], tau * m))])


def controller_delay(process: Any, ctrl: Controller) -> int:
    """The length of the input register a controller reads: the delay it was built for."""
    m, p = process.n_inputs, process.n_outputs
    return (ctrl.By.shape[1] - p) // m


def plant_delay(process: Any, delay: int | None) -> int:
    """The plant's true delay for a loop: ``delay``, or the process's nominal one."""
    if delay is None:
        return process.tau
    d = as_int("delay", delay, minimum=0)
    if d > process.alpha:
        raise ValueError(f"delay: expected at most the trial length alpha = {process.alpha}, got {d}")
    return d


def natural_loop(process: Any, ctrl: Controller, *, w_name: str = "w", ctrl_name: str = "xh",
                 delay: int | None = None, register: int | None = None) -> UncertainLoop:
    """The loop in the states that exist, ``[x; r; c]``; input ``w(t)`` read by the command issued at t.

    ``delay``: the plant's true input delay (default the process's nominal one); where it is not the
    controller's, the register holds the last ``max`` of the two (or ``register``: one length for every
    delay of a range, so that the loops of a switching delay share one state) commands.
    """
    d = plant_delay(process, delay)
    # the form below has the process's own register: agreeing on another delay takes the general one
    if d != controller_delay(process, ctrl) or d != process.tau or register is not None:
        return _mismatched_loop(process, ctrl, d, w_name=w_name, ctrl_name=ctrl_name, register=register)
    B, C, Bd = process.B, process.C, process.Bd
    D, Fa, Fb = uncertainty_of(process)
    n, m = B.shape
    p, tau = C.shape[0], process.tau
    Aa, Ba, _ = _augmented(process)
    N, nc = Aa.shape[0], ctrl.Ac.shape[0]
    Cm = np.zeros((p + tau * m, N))                 # y_m = [y; r]
    Cm[:p, :n] = C
    Cm[p:, n:] = np.eye(tau * m)
    if tau == 0:
        Fa_a, Fb_a = Fa, Fb
    else:
        Fa_a = np.hstack([Fa, Fb, np.zeros((Fa.shape[0], (tau - 1) * m))])   # dB acts on u(t - tau) = r_0
        Fb_a = np.zeros_like(Fb)
    Az = np.block([[Aa + Ba @ ctrl.Dy @ Cm, Ba @ ctrl.Cc], [ctrl.By @ Cm, ctrl.Ac]])
    Fz = np.hstack([Fa_a + Fb_a @ ctrl.Dy @ Cm, Fb_a @ ctrl.Cc])
    zeros_c = np.zeros((nc, D.shape[1]))
    if tau == 0:        # the command reaches the plant at once
        Cv, Dv = np.hstack([ctrl.Dy @ Cm, ctrl.Cc]), ctrl.Dw
    else:               # u(t - tau), the oldest register entry
        Cv, Dv = np.zeros((m, N + nc)), np.zeros_like(ctrl.Dw)
        Cv[:, n:n + m] = np.eye(m)
    states = ([f"x[{i}]" for i in range(n)] + [f"u(t-{tau - j})[{c}]" for j in range(tau) for c in range(m)]
              + [f"{ctrl_name}[{i}]" for i in range(nc)])
    return UncertainLoop(A=Az, Bw=np.vstack([Ba @ ctrl.Dw, ctrl.Bw]),
                         Bd=np.vstack([Bd, np.zeros((N - n + nc, Bd.shape[1]))]),
                         C=np.hstack([C, np.zeros((p, N - n + nc))]),
                         D0=np.vstack([D, np.zeros((N - n, D.shape[1])), zeros_c]),
                         F=Fz, G=Fb_a @ ctrl.Dw, Cv=Cv, Dv=Dv, dt=process.plant.dt, name="causal closed loop",
                         states=tuple(states), w_name=w_name, v_name=applied_label(tau))


def plant_time_loop(process: Any, ctrl: Controller, *, w_name: str = "w") -> UncertainLoop:
    """The same loop at plant time: state ``[x; y(t-tau)..y(t-1); v(t-tau)..v(t-1); c(t-tau)]``
    (the ``v`` register only for a controller that reads the input register).

    Its input is the set-point as the plant feels it, ``w(t - tau)`` (``y_r(t)`` for the
    indirect law); from rest it gives the outputs of :func:`natural_loop` exactly.
    """
    A, B, C, Bd = process.A, process.B, process.C, process.Bd
    D, Fa, Fb = uncertainty_of(process)
    n, m = B.shape
    p, tau = C.shape[0], process.tau
    if controller_delay(process, ctrl) != tau:
        raise ValueError(f"plant_time_loop: the controller is built for a delay of {controller_delay(process, ctrl)}"
                         f" samples, the plant has {tau}: the set-point then reaches the plant shifted in time and"
                         " the loop has no repetitive-process form at plant time; judge it by the lifted"
                         " trial-to-trial map over a trial (ilc_control.analysis.delay)")
    nc = ctrl.Ac.shape[0]
    # the register of applied inputs is kept only for a controller that reads it (the predictor's);
    # for the augmented observer it would be tau m unobservable states that slow every LMI down
    uses_register = bool(np.any(ctrl.Dy[:, p:]) or np.any(ctrl.By[:, p:]))
    ny, nv = tau * p, (tau * m if uses_register else 0)
    N = n + ny + nv + nc
    iy, iv, ic = n, n + ny, n + ny + nv
    # the controller's measurement y_m = [y(t - tau); r(t - tau)] = [oldest y; the v register]
    Mm = np.zeros((p + tau * m, N))
    if tau == 0:
        Mm[:p, :n] = C
    else:
        Mm[:p, iy:iy + p] = np.eye(p)
        Mm[p:p + nv, iv:iv + nv] = np.eye(nv)
    Kv = ctrl.Dy @ Mm                               # v = Kv xi + Cc c + Dw w
    Kv[:, ic:] += ctrl.Cc
    Az = np.zeros((N, N))
    Az[:n, :n] = A
    Az[:n] += B @ Kv
    if tau:
        Az[iy:iy + ny - p, iy + p:iy + ny] = np.eye(ny - p)     # shift the output register
        Az[iy + ny - p:iy + ny, :n] = C                        # ... and append y(t)
        if nv:
            Az[iv:iv + nv - m, iv + m:iv + nv] = np.eye(nv - m)     # shift the applied inputs
            Az[iv + nv - m:iv + nv] = Kv                           # ... and append v(t)
    Az[ic:] += ctrl.By @ Mm
    Az[ic:, ic:] += ctrl.Ac
    Bw = np.zeros((N, ctrl.Dw.shape[1]))
    Bw[:n] = B @ ctrl.Dw
    if tau and nv:
        Bw[iv + nv - m:iv + nv] = ctrl.Dw
    Bw[ic:] = ctrl.Bw
    Fz = Fb @ Kv
    Fz[:, :n] += Fa
    Bdz = np.zeros((N, Bd.shape[1]))
    Bdz[:n] = Bd
    Cz = np.zeros((p, N))
    Cz[:, :n] = C
    D0 = np.zeros((N, D.shape[1]))
    D0[:n] = D
    return UncertainLoop(A=Az, Bw=Bw, Bd=Bdz, C=Cz, D0=D0, F=Fz, G=Fb @ ctrl.Dw, Cv=Kv, Dv=ctrl.Dw,
                         dt=process.plant.dt, name=f"causal loop at plant time, tau={tau}", w_name=w_name,
                         v_name=applied_label(tau))


def _mismatched_loop(process: Any, ctrl: Controller, d: int, *, w_name: str, ctrl_name: str,
                     register: int | None = None) -> UncertainLoop:
    """:func:`natural_loop` for a plant whose delay ``d`` is not the controller's: state
    ``[x; u(t-R) .. u(t-1); c]`` with ``R = max(d, tau_c)`` (or ``register``, if longer)."""
    A, B, C, Bd = process.A, process.B, process.C, process.Bd
    D, Fa, Fb = uncertainty_of(process)
    n, m = B.shape
    p = C.shape[0]
    tc = controller_delay(process, ctrl)
    R = max(d, tc, register or 0)
    N, nc = n + R * m, ctrl.Ac.shape[0]
    Cm = np.zeros((p + tc * m, N))                  # y_m = [y; the controller's own last tc commands]
    Cm[:p, :n] = C
    Cm[p:, n + (R - tc) * m:] = np.eye(tc * m)
    Uz, Uc, Uw = ctrl.Dy @ Cm, ctrl.Cc, ctrl.Dw     # u(t) = Uz z + Uc c + Uw w
    if d == 0:                                      # the command acts at once
        Vz, Vc, Vw = Uz, Uc, Uw
    else:                                           # u(t - d): register block R - d
        Vz, Vc, Vw = np.zeros((m, N)), np.zeros((m, nc)), np.zeros_like(Uw)
        Vz[:, n + (R - d) * m:n + (R - d + 1) * m] = np.eye(m)
    Az = np.zeros((N + nc, N + nc))
    Az[:n, :n] = A
    Az[:n, :N] += B @ Vz
    Az[:n, N:] = B @ Vc
    for j in range(R - 1):                          # shift the register ...
        Az[n + j * m:n + (j + 1) * m, n + (j + 1) * m:n + (j + 2) * m] = np.eye(m)
    if R:                                           # ... and append u(t)
        Az[N - m:N, :N] = Uz
        Az[N - m:N, N:] = Uc
    Az[N:, :N] = ctrl.By @ Cm
    Az[N:, N:] = ctrl.Ac
    Bw = np.zeros((N + nc, Uw.shape[1]))
    Bw[:n] = B @ Vw
    if R:
        Bw[N - m:N] = Uw
    Bw[N:] = ctrl.Bw
    Fz = np.hstack([Fb @ Vz, Fb @ Vc])
    Fz[:, :n] += Fa
    states = ([f"x[{i}]" for i in range(n)] + [f"u(t-{R - j})[{c}]" for j in range(R) for c in range(m)]
              + [f"{ctrl_name}[{i}]" for i in range(nc)])
    return UncertainLoop(A=Az, Bw=Bw, Bd=np.vstack([Bd, np.zeros((N - n + nc, Bd.shape[1]))]),
                         C=np.hstack([C, np.zeros((p, N - n + nc))]),
                         D0=np.vstack([D, np.zeros((N - n + nc, D.shape[1]))]), F=Fz, G=Fb @ Vw,
                         Cv=np.hstack([Vz, Vc]), Dv=Vw, dt=process.plant.dt,
                         name=f"causal closed loop, plant delay {d}, controller built for {tc}",
                         states=tuple(states), w_name=w_name, v_name=applied_label(d))


def delay_free_uncertain(process: Any, Ktilde: np.ndarray, Ltilde: np.ndarray, W: np.ndarray, *,
                         name: str = "delay-free model (11)", w_name: str = "w") -> UncertainLoop:
    """The paper's delay-free model (11) / (61) with its uncertainty, as an :class:`UncertainLoop`."""
    from .composite import Composite

    c = Composite.of(process, process.radius)
    return UncertainLoop(A=c.closed_loop_A(Ktilde, Ltilde), Bw=c.B1 @ W, Bd=c.Bdh, C=c.Ct, D0=c.D0u,
                         F=c.F1 + c.Fb @ Ktilde, G=c.Fb @ W, Cv=Ktilde, Dv=W, dt=process.plant.dt, name=name,
                         states=tuple([f"xh[{i}]" for i in range(c.n)] + [f"eh[{i}]" for i in range(c.n)]),
                         w_name=w_name)


def observable_part(loop: UncertainLoop, *, tol: float = 1e-9) -> tuple[UncertainLoop, float]:
    """The part of the loop seen by its output and by the uncertainty, and the spectral radius of the rest.

    In orthonormal coordinates ``[observable; unobservable]`` (from ``[C; F]``) the loop is
    ``A = [[Ao, 0], [A21, Auo]]``, ``C = [Co 0]``, ``F = [Fo 0]`` for every Delta: the unobservable
    states never reach the error or the uncertainty, so the trial-to-trial dynamics of the
    error are those of the observable part, and the whole loop is stable along the trial iff that
    part is and ``rho(Auo) < 1`` (it does not depend on Delta). The observer-predictor loop at
    plant time has 10 such states of 24 at tau = 10: the LMIs shrink accordingly. ``Cv`` of the
    result is ``Cv`` restricted (the applied input of the part; use the full loop to simulate).
    Returns the loop itself and 0.0 when nothing is unobservable (or the invariance cannot be
    verified to ``tol``).
    """
    A = loop.A
    N = A.shape[0]
    Cf = np.vstack([loop.C, loop.F])
    scale = max(1.0, float(np.linalg.norm(A, 2)), float(np.linalg.norm(Cf, 2)))
    basis = np.zeros((N, 0))
    V = Cf.T
    for _ in range(N):              # orthogonal Krylov sequence of A' from [C; F]'
        V = V - basis @ (basis.T @ V)
        U, sv, _ = np.linalg.svd(V, full_matrices=False)
        k = int(np.sum(sv > tol * scale))
        if k == 0:
            break
        basis = np.hstack([basis, U[:, :k]])
        V = A.T @ U[:, :k]
        if basis.shape[1] >= N:
            break
    k = basis.shape[1]
    if k >= N:
        return loop, 0.0
    Q = np.linalg.qr(np.hstack([basis, np.eye(N)]))[0][:, :N]       # [observable | complement]
    Qo, Qu = Q[:, :k], Q[:, k:]
    # verify the invariance the reduction rests on, to round-off
    resid = max(np.max(np.abs(Cf @ Qu)), np.max(np.abs(Qo.T @ A @ Qu)))
    rho_u = float(np.max(np.abs(np.linalg.eigvals(Qu.T @ A @ Qu))))
    if resid > 1e3 * tol * scale or rho_u >= 1:
        return loop, 0.0
    return dataclasses.replace(loop, A=Qo.T @ A @ Qo, Bw=Qo.T @ loop.Bw, Bd=Qo.T @ loop.Bd, C=loop.C @ Qo,
                               D0=Qo.T @ loop.D0, F=loop.F @ Qo, Cv=loop.Cv @ Qo,
                               name=loop.name + " (part seen by y and Delta)", states=()), rho_u


def learning_loop(law: Any, process: Any, model: str) -> UncertainLoop:
    """The loop the learning LMIs and certificates are posed on: at plant time, and for the loop
    that runs only its part seen by the error and the uncertainty (:func:`observable_part`, exact;
    the paper's delay-free model is used as it stands)."""
    loop = law.uncertain_loop(process, model, "plant")
    return observable_part(loop)[0] if model == "causal" else loop
