"""The direct-type law (60): observer ``Ld``, ``Kd1`` on the predicted state, ``Kd2, Kd3`` PD on e_k.

``u_k+1(t) = u_k(t) + Kd1 (x_p,k+1(t) - x_p,k(t)) + Kd2 e_k(t + tau) + Kd3 (e_k(t+tau+1) - e_k(t+tau))``,
``u_0 = 0``, with ``x_p`` the tau-step prediction from the observer with gain ``Ld``
(ERRATA A8: the difference is between trials at the same time). Shapes: ``Ld`` (n, p),
``Kd1`` (m, n), ``Kd2`` and ``Kd3`` (m, p).
"""

from dataclasses import dataclass, field
from typing import Any, ClassVar

import control as ct
import numpy as np

from .._validation import Matrix, as_real, choice
from .base import Law
from .causal import (Controller, UncertainLoop, controller_delay, delay_free_uncertain,
                     natural_loop, plant_time_loop, predictor_controller)
from .closedloop import time_varying_loop
from .filtered import FilteredLearning
from .labels import learnt_label
from .composite import Composite, observer_term
from .indirect import MODELS, _with_delay
from .repetitive import RepetitiveProcess, loop_repetitive_process, repetitive_process

__all__ = ["DirectLaw"]


@dataclass(frozen=True, eq=False)
class DirectLaw(FilteredLearning, Law):
    """The direct-type ILC law (60).

    Examples
    --------
    >>> import ilc_control as ilc
    >>> g = ilc.DirectLaw(Ld=[1.4021, -0.4633], Kd1=[-1.2286, -0.7253], Kd2=0.5735, Kd3=0.4089)
    >>> g.Kd1.shape, g.Ld.shape
    ((1, 2), (2, 1))
    """

    Ld: Matrix
    Kd1: Matrix
    Kd2: Matrix
    Kd3: Matrix
    source: str = field(default="", compare=False, kw_only=True)
    tau: int | None = field(default=None, kw_only=True)
    #: the learning filter over the learnt feed-forward (the command less ``Kd1 x_p``): the pole ``q`` of a
    #: first-order low-pass run forward, then backward (zero phase); 0: none (the paper's law (60))
    filter_pole: float = field(default=0.0, kw_only=True)
    #: the learning lead: the update reads ``e_k(t + tau + lead)``; 0: (60)'s own
    error_lead: int = field(default=0, kw_only=True)

    KIND: ClassVar[str] = "direct"
    GAINS: ClassVar[tuple[str, ...]] = ("Ld", "Kd1", "Kd2", "Kd3")
    COLUMNS: ClassVar[tuple[str, ...]] = ("Ld",)

    def __post_init__(self) -> None:
        self._validate_gains()
        self._check_filter()

    def shapes(self, process: Any) -> dict[str, tuple[int, int]]:
        n, m, p = process.n_states, process.n_inputs, process.n_outputs
        return {"Ld": (n, p), "Kd1": (m, n), "Kd2": (m, p), "Kd3": (m, p)}

    @property
    def Kd(self) -> np.ndarray:
        """``Kd2 - Kd3``, the coefficient of e_k(t-1) in (62)."""
        return self.Kd2 - self.Kd3

    def Ktilde(self, C: np.ndarray) -> np.ndarray:
        """``K~d = [Kd1, 0]`` of (62)."""
        return np.hstack([self.Kd1, np.zeros((self.Kd1.shape[0], C.shape[1]))])

    def Ltilde(self, C: np.ndarray) -> np.ndarray:
        """``L~d = [[0, Ld C], [0, -Ld C]]`` of (62)."""
        return observer_term(self.Ld, C)

    def A_hat(self, process: Any, kappa: float | np.ndarray = 0.0) -> np.ndarray:
        """``A^d`` of (62) at a frozen ``Delta = kappa I``."""
        self.check(process)
        c = Composite.of(process, process.radius)
        return c.closed_loop_A(self.Ktilde(process.C), self.Ltilde(process.C), kappa)

    def closed_loop(self, process: Any, model: str = "causal", *, delay: int | None = None) -> ct.StateSpace:
        """The nominal loop within one trial ``k >= 1`` as a ``control.StateSpace``.

        Input ``w`` is the law's feed-forward part,
        ``u_k(t) - Kd1 x_p,k(t) + Kd2 e_k(t+tau) + Kd3 (...)``, so that
        ``u_k+1(t) = w(t) + Kd1 x_p,k+1(t)``. ``model="causal"``: the loop that runs, with the
        true delay (``delay``, default the process's nominal ``tau``; the controller is built for
        :attr:`tau`); ``"delay_free"``: the paper's model (61).
        """
        choice("model", model, MODELS)
        return self.uncertain_loop(process, model, delay=delay).statespace(0.0, with_input=True)

    def controller(self, process: Any) -> Controller:
        """The law within one trial as a controller: observer, predictor, ``u = w + Kd1 x_p``."""
        self.check(process)
        return predictor_controller(process, self.Ld, np.eye(process.n_inputs), self.Kd1, self.design_tau(process))

    def uncertain_loop(self, process: Any, model: str = "causal", frame: str = "natural", *,
                       delay: int | None = None) -> UncertainLoop:
        """The loop within one trial with its uncertainty (input: the feed-forward ``u_ff``), for certificates.

        ``delay``: the plant's true delay (default the process's nominal ``tau``)."""
        choice("model", model, MODELS)
        choice("frame", frame, ("natural", "plant"))
        if model == "delay_free":
            self.check(process)
            return delay_free_uncertain(process, self.Ktilde(process.C), self.Ltilde(process.C),
                                        np.eye(process.n_inputs), name="delay-free closed loop (61)", w_name="u_ff")
        ctrl = self.controller(process)
        if frame == "natural":
            return natural_loop(process, ctrl, w_name=learnt_label("u_ff", controller_delay(process, ctrl)),
                                delay=delay)
        return plant_time_loop(_with_delay(process, delay), ctrl, w_name="u_ff")

    @property
    def learning_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Kd, Kd3)``: the change of the applied input is ``Kd e_k(t) + Kd3 e_k(t + 1)`` (+ Kd1 dx_p)."""
        self._pd_only("learning_gains")
        return self.Kd, self.Kd3

    def time_varying(self, process: Any, kappa: np.ndarray) -> ct.NonlinearIOSystem:
        """The causal loop within one trial on the uncertain plant, one realisation ``kappa(t)``."""
        self.check(process)
        return time_varying_loop(process, self.Ld, self.Kd1, kappa)

    def repetitive_form(self, process: Any, kappa: float = 0.0, model: str = "delay_free") -> RepetitiveProcess:
        """The repetitive process (63) at a frozen ``Delta = kappa I`` (``model="causal"``: the loop that runs)."""
        kappa = as_real("kappa", kappa)
        choice("model", model, MODELS)
        self._pd_only("repetitive_form")
        if model == "causal":
            return loop_repetitive_process(self.uncertain_loop(process, "causal", "plant"), self.Kd, self.Kd3,
                                           kappa)
        c = Composite.of(process, process.radius)
        B1 = c.B1_at(kappa)
        return repetitive_process(c, self.A_hat(process, kappa), B1 @ self.Kd, B1 @ self.Kd3, kappa)

    def lifted_map(self, process: Any, kappa: float = 0.0) -> np.ndarray:
        """The trial-to-trial error map over one finite trial as a matrix, ``e_k+1 = G_T e_k``."""
        return self.repetitive_form(process, kappa).lifted(process.samples)
