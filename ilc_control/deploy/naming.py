"""The delay a trial ran with, named from its commands and outputs by the plant's model and its stated uncertainty.

After a trial, each candidate delay ``d`` of the process's range predicts the measured outputs from the
commands issued (from the first one before the trial on, the plant at rest before it): the model plant
behind a register of ``d`` samples, ``H_d u``. On a plant that is not the model the prediction is off by
the model's error, which on the case study is far larger than what one sample of delay changes: at
``||Delta|| = 0.02`` the model's error left residuals of 3.6e5 bar^2 over a trial where the delays'
predictions differed by 1e4. So the residual is taken after the model's error is fitted
out: with the process's uncertainty ``A + D Delta Fa``, ``B + D Delta Fb``, the ``q x q`` coefficients of
``Delta`` are fitted to the trial for each delay by Gauss-Newton on the simulated plant (the derivatives
from the plant's sensitivity to each coefficient), started from ``Delta = 0`` and from the last named
trial's fit, whichever explains the trial better: the plant's uncertainty is the same from trial to trial.

The delay named is the one with the smallest residual, when the likelihood ratio against the next one,
``n log(R_next / R_best)`` for Gaussian noise of unknown variance on the ``n`` samples (every delay has the
same number of fitted coefficients), passes the chi-square quantile of one degree of freedom at
:data:`LEVEL`; otherwise none is. This is a model-based output-error test (Ljung, *System Identification:
Theory for the User*, 2nd ed., 1999, chapters 7 and 16, with the delay as the structure to choose).

Not modelled: a disturbance that repeats from trial to trial at the plant. It is in every delay's
residual alike, so where it dominates no delay is named and the learning keeps the fit (fail safe).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: the level of the likelihood-ratio test that must prefer one delay's plant over every other's
LEVEL = 0.01
#: Gauss-Newton steps at most in fitting the uncertainty's coefficients to a trial, for each delay (on
#: the case study 2 % off the model a fit took a median of 6 simulations, at most 40, halvings included)
FIT_STEPS = 10
#: a fit ends when a step lowers its residual by less than this fraction: the test compares residuals at a
#: ratio of about 1.03 (n = 205 samples), the right delay's falls by orders of magnitude
FIT_TOL = 1e-3

__all__ = ["DelayNamer", "LEVEL", "FIT_STEPS", "FIT_TOL"]


class DelayNamer:
    """Names the delay of a trial from what it issued and measured (see the module's text)."""

    def __init__(self, process: Any) -> None:
        self.process = process
        #: the uncertainty's coefficients fitted in the last named trial (the next fits start there too)
        self.fitted: np.ndarray | None = None
        self._last_fit: dict[int, np.ndarray] = {}

    def _simulate(self, Delta: np.ndarray, ud: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(y, Phi)``: the plant at ``Delta`` from rest on the inputs ``ud`` that reach it ``(S, m)``, its
        outputs ``(S p,)`` after each step's count of steps, and their derivatives in the coefficients of
        ``Delta`` ``(S p, q q)`` (none without an uncertainty)."""
        A, B, C = self.process.A, self.process.B, self.process.C
        unc = self.process.uncertainty
        S, p = ud.shape[0], C.shape[0]
        if unc is not None:
            Dm, Fa, Fb = (np.asarray(M, dtype=float) for M in (unc.D, unc.Fa, unc.Fb))
            A, B = A + Dm @ Delta @ Fa, B + Dm @ Delta @ Fb
        x = _states(A, B, ud)                   # (S, n)
        y = (x @ C.T).reshape(-1)
        if unc is None:
            return y, np.zeros((S * p, 0))
        rows, cols = Delta.shape
        z = x @ Fa.T + ud @ Fb.T                # (S, cols): what Delta multiplies
        # d x / d Delta_ij: the plant at Delta driven by D e_i z_j
        J = np.zeros((S * p, rows * cols))
        for i in range(rows):
            for j in range(cols):
                J[:, i * cols + j] = (_states(A, Dm[:, i:i + 1], z[:, j:j + 1]) @ C.T).reshape(-1)
        return y, J

    def _start(self, ud: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Delta, residual, Phi)`` at the better start of ``Delta = 0`` and the last named trial's fit (the
        plant's uncertainty is the same from trial to trial: started there, a fit need not find it again)."""
        unc = self.process.uncertainty
        zero = np.zeros((0, 0)) if unc is None else np.zeros((np.asarray(unc.D).shape[1], np.asarray(unc.Fa).shape[0]))
        best = None
        for Delta in (zero,) if self.fitted is None else (zero, self.fitted):
            with np.errstate(all="ignore"):
                pred, J = self._simulate(Delta, ud)
                r = y - pred
            if np.all(np.isfinite(r)) and (best is None or r @ r < best[1] @ best[1]):
                best = (Delta, r, J)
        assert best is not None                 # Delta = 0 is the model itself: always finite
        return best

    def _residual(self, d: int, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Delay ``d``'s residual on the outputs ``y`` ``(S p,)`` after the uncertainty's coefficients are
        fitted by Gauss-Newton (at most :data:`FIT_STEPS` steps from :meth:`_start`, each halved until it
        lowers the residual; one that does not after 12 halvings ends the fit)."""
        S = u.shape[0]
        ud = np.zeros_like(u)
        if d < S:
            ud[d:] = u[:S - d]                  # the register: what reaches the plant at each step
        Delta, r, J = self._start(ud, y)
        for _ in range(FIT_STEPS if J.shape[1] else 0):
            if r @ r <= 1e-24 * (y @ y):        # explained to rounding (the model itself): nothing to fit
                break
            step = np.linalg.lstsq(J, r, rcond=None)[0].reshape(Delta.shape)
            for _ in range(12):                 # the step halved until it lowers the residual
                with np.errstate(all="ignore"):
                    pred, J_new = self._simulate(Delta + step, ud)
                    r_new = y - pred
                    lower = bool(np.all(np.isfinite(r_new)) and r_new @ r_new < r @ r)
                if lower:
                    break
                step = step / 2
            else:
                break
            done = r_new @ r_new > (1 - FIT_TOL) * (r @ r)      # no longer worth a step
            Delta, r, J = Delta + step, r_new, J_new
            if done:
                break
        self._last_fit[d] = Delta
        return r

    def residuals(self, issued: np.ndarray, seen: np.ndarray) -> dict[int, np.ndarray]:
        """Each delay's residual: the outputs less the delay's plant with the uncertainty's coefficients
        fitted."""
        return {d: self._residual(d, issued, seen.reshape(-1)) for d in self.process.delays}

    def name(self, issued: np.ndarray, seen: np.ndarray) -> tuple[int | None, dict[str, Any]]:
        """``(delay, {"ratio": ...})`` for a trial that issued ``issued`` ``(S, m)`` and measured ``seen``
        ``(S, p)`` (each output before the command of that step), or ``(None, {"reason": ...})``."""
        from scipy.stats import chi2

        res = self.residuals(issued, seen)
        R = {d: float(np.sum(r ** 2)) for d, r in res.items()}
        best = min(R, key=lambda d: R[d])
        rest = min(R[d] for d in R if d != best)
        n = seen.size
        if not rest > R[best] * np.exp(chi2.ppf(1 - LEVEL, 1) / n):
            return None, {"reason": f"no delay's plant explains the trial better than the others' (residuals"
                                    f" {', '.join(f'{d}: {R[d]:.4g}' for d in sorted(R))})"}
        return best, {"ratio": float(n * np.log(rest / R[best])) if R[best] > 0 else None}

    def learn(self, d: int) -> None:
        """Delay ``d`` was named in the trial :meth:`name` judged last: its fit starts the next fits."""
        if self.process.uncertainty is not None:
            self.fitted = self._last_fit[d]

    def state(self) -> dict[str, Any]:
        return {"fitted": None if self.fitted is None else self.fitted.tolist()}

    def restore(self, state: dict[str, Any]) -> None:
        f = state["fitted"]
        self.fitted = None if f is None else np.asarray(f, dtype=float)


def _states(A: np.ndarray, B: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The states ``(S, n)`` of ``x(s + 1) = A x(s) + B u(s)`` from rest, ``x(0) = 0``, for the inputs ``U``
    ``(S, k)``: each input's transfer functions to the states, ``adj(zI - A) b / det(zI - A)``, filtered (a
    loop in C, not in Python). The adjugate's coefficients by Faddeev-LeVerrier: ``N_0 = I``,
    ``c_k = -tr(A N_k-1) / k``, ``N_k = A N_k-1 + c_k I`` (scipy's ``ss2tf`` took three quarters of the
    naming's time)."""
    from scipy.signal import lfilter

    n, k = B.shape
    den, N, Ns = np.ones(n + 1), np.eye(n), []
    for j in range(1, n + 1):
        Ns.append(N)
        AN = A @ N
        den[j] = -np.trace(AN) / j
        N = AN + den[j] * np.eye(n)
    x = np.zeros((U.shape[0], n))
    for i in range(k):
        # z^-1 (N_0 b + N_1 b z^-1 + ...) / (1 + c_1 z^-1 + ...): strictly proper, a leading zero
        num = np.column_stack([np.zeros(n)] + [M @ B[:, i] for M in Ns])       # (n, n + 1)
        for r in range(n):
            x[:, r] += lfilter(num[r], den, U[:, i])
    return x
