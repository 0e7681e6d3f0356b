"""What a :class:`~ilc_control.Runtime` does differently for each law: one class per law, chosen once from
the law's kernel form, so that the runtime calls methods where it tested the law's kind.

Each holds its law's gains, the profile it learns from trial to trial (the indirect law's set-point
``y_r``, the direct law's feed-forward from ``u_k-1`` and ``x_p,k-1``), the part of each command known
before the trial, the command within it, the learning update at the trial's end, and the fields of its
saved state. The trial's shared state (the observer, the predictor, the commands, the errors) stays the
runtime's.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from scipy.signal import lfilter

from .._validation import as_matrix
from ..sim.forms import DirectForm, IndirectForm

__all__ = ["LawSteps", "IndirectSteps", "DirectSteps", "steps_for"]


class LawSteps(ABC):
    """The law-specific part of a runtime (the base: what every law answers). ``L`` is the observer's gain,
    ``lead`` how far ahead a command is issued, ``start`` when the observer starts (``-lead`` for a plant
    whose state holds the input register), ``measured`` whether the inner law reads the measured output."""

    kind = ""
    L: np.ndarray
    lead: int
    start: int
    measured: bool

    def __init__(self, rt: Any) -> None:
        self.rt = rt

    def setpoint(self) -> np.ndarray | None:
        return None

    def feedforward(self) -> np.ndarray | None:
        return None

    def input(self) -> np.ndarray:
        """The feed-forward profile of the last finished trial (``(T, m)``)."""
        return self.rt._hist_done

    @abstractmethod
    def profile(self) -> np.ndarray:
        """The profile a machine runs the next trial from (``(T, p)`` set-point or ``(T, m)`` feed-forward)."""

    def feedback(self) -> bool:
        """Whether the law's feedback on the predicted state runs in the current trial."""
        return True

    @abstractmethod
    def known(self) -> np.ndarray:
        """The part of every command of the next trial known before it, ``(T, m)``."""

    def begin(self) -> None:
        """A trial starts."""

    @abstractmethod
    def command(self, jc: int) -> np.ndarray:
        """The command issued for plant time ``jc`` from the predicted state (before limits)."""

    @abstractmethod
    def end(self, predicted: Any) -> None:
        """The trial ended (its commands in the runtime's history): learn."""

    def save(self, data: dict[str, Any]) -> None:
        """Add this law's fields to a saved state."""

    def restore(self, state: dict[str, Any]) -> None:
        """Read this law's fields back from a saved state."""


class IndirectSteps(LawSteps):
    """The indirect law: the inner loop ``u = K1 y_r + G x_p`` (``K1`` on the measured output where the
    loop measures it), the set-point learnt by the filtered PD update."""

    kind = "indirect"

    def __init__(self, rt: Any, f: IndirectForm) -> None:
        super().__init__(rt)
        self.L, self.K1, self.K2, self.G, self.K3, self.K4 = f.L, f.K1, f.K2, f.G, f.K3, f.K4
        self.elead, self.qpole, self.measured, self.lead, self.start = f.elead, f.qpole, f.measured, f.lead, f.start
        self.yr = np.zeros((rt.T, rt.p))

    def setpoint(self) -> np.ndarray:
        return self.yr

    def profile(self) -> np.ndarray:
        return self.yr

    def known(self) -> np.ndarray:
        return self.yr @ self.K1.T

    def begin(self) -> None:
        self.rt._e[:] = 0.0                 # the kernel's errors of the trial being run

    def command(self, jc: int) -> np.ndarray:
        rt = self.rt
        if self.measured:
            return rt._ff[jc] - self.K1 @ rt._y + self.K2 @ rt._xp
        return rt._ff[jc] + self.G @ rt._xp

    def end(self, predicted: Any) -> None:
        # the next trial's set-point, learnt now (the kernels do it as the next trial starts: the same
        # numbers), so that setpoint and state() between trials are what the next trial uses:
        # y_r <- Q (y_r + K3 e(t + l) + K4 (e(t + l + 1) - e(t + l))), both indices held at the last
        # sample; Q the zero-phase learning filter (none for the paper's law)
        e, en = _led(self.rt._e, self.elead)
        self.yr = _zero_phase(self.yr + e @ self.K3.T + (en - e) @ self.K4.T, self.qpole)

    def save(self, data: dict[str, Any]) -> None:
        data["setpoint"] = self.yr.tolist()

    def restore(self, state: dict[str, Any]) -> None:
        self.yr = as_matrix("state['setpoint']", state.get("setpoint"), (self.rt.T, self.rt.p)).copy()


class DirectSteps(LawSteps):
    """The direct law (60): ``u_k = u_k-1 + Kd1 x_p + Kd2 (x_p - x_p,k-1) + Kd3 (e(t+1) - e(t))`` arranged as
    a feed-forward known before the trial plus ``Kd1 x_p`` (trial 0: the open loop, unless it runs its
    feedback from trial 0)."""

    kind = "direct"

    def __init__(self, rt: Any, f: DirectForm) -> None:
        super().__init__(rt)
        self.L, self.Kd1, self.Kd2, self.Kd3 = f.Ld, f.Kd1, f.Kd2, f.Kd3
        self.elead, self.qpole = f.elead, f.qpole
        self.lead, self.start, self.measured = int(rt.law.design_tau(rt.process)), 0, False
        N = f.A.shape[0]
        self.u_prev, self.xp_prev, self.xp_now = np.zeros((rt.T, rt.m)), np.zeros((rt.T, N)), np.zeros((rt.T, N))
        self.e_prev = np.zeros((rt.T, rt.p))

    def feedforward(self) -> np.ndarray:
        return self.rt._ff if self.rt.t is not None else self.known()

    def input(self) -> np.ndarray:
        return self.u_prev

    def profile(self) -> np.ndarray:
        return self.feedforward()

    def feedback(self) -> bool:
        # trial 0 runs the open loop u_0 = 0 unless the law runs its feedback from trial 0
        return self.rt.trial > 0 or self.rt.feedback_trial0

    def known(self) -> np.ndarray:
        rt = self.rt
        if rt.trial > 0:
            # (60) as a feed-forward: u_k-1 - Kd1 x_p,k-1 + Kd2 e(t + l) + Kd3 (e(t + l + 1) - e(t + l)),
            # filtered by Q where the law has a learning filter
            e, en = _led(self.e_prev, self.elead)
            ff = self.u_prev - self.xp_prev @ self.Kd1.T + e @ self.Kd2.T + (en - e) @ self.Kd3.T
            return _zero_phase(ff, self.qpole)
        return np.zeros((rt.T, rt.m))

    def command(self, jc: int) -> np.ndarray:
        rt = self.rt
        self.xp_now[jc] = rt._xp
        if self.feedback():
            return rt._ff[jc] + self.Kd1 @ rt._xp
        return rt._ff[jc]

    def end(self, predicted: Any) -> None:
        rt = self.rt
        if predicted is not None:
            self.xp_now[:] = np.asarray(predicted, dtype=float).reshape(self.xp_now.shape)
        self.u_prev = rt._hist.copy()
        self.xp_prev = self.xp_now.copy()
        self.e_prev = rt._e.copy()

    def save(self, data: dict[str, Any]) -> None:
        data["xp_prev"] = self.xp_prev.tolist()

    def restore(self, state: dict[str, Any]) -> None:
        rt = self.rt
        self.u_prev = rt._hist_done.copy()
        self.xp_prev = as_matrix("state['xp_prev']", state.get("xp_prev"), (rt.T, rt._A.shape[0])).copy()
        self.e_prev = rt._e.copy()


def steps_for(rt: Any, form: IndirectForm | DirectForm) -> LawSteps:
    """The steps of the law whose kernel form is ``form``."""
    return IndirectSteps(rt, form) if isinstance(form, IndirectForm) else DirectSteps(rt, form)


def _led(E: np.ndarray, lead: int) -> tuple[np.ndarray, np.ndarray]:
    """``(e(t + lead), e(t + lead + 1))`` of a trial's errors, both indices held at the last sample."""
    T = E.shape[0]
    ta = np.minimum(np.arange(T) + lead, T - 1)
    return E[ta], E[np.minimum(ta + 1, T - 1)]


def _zero_phase(v: np.ndarray, q: float) -> np.ndarray:
    """``Q v``: the first-order low-pass of pole ``q`` forward, then backward, each channel (none at 0)."""
    if q > 0.0:
        v = lfilter([1.0 - q], [1.0, -q], v, axis=0)
        v = lfilter([1.0 - q], [1.0, -q], v[::-1], axis=0)[::-1]
    return np.ascontiguousarray(v)
