"""The indirect (two-loop) scheme of Fig. 1: the inner law (observer ``L``, feedback ``K1, K2``)
and, on top of it, the PD set-point law (23) (``K3, K4``).

Shapes (n states, m inputs, p outputs): ``L`` (n, p), ``K1`` (m, p), ``K2`` (m, n),
``K3`` and ``K4`` (p, p). Scalars and 1-D rows are accepted where the shape is
unambiguous, so ``IndirectLaw(L=[1.3762, -0.9085], K1=1.0637, ...)`` works for the case study.

Inner law, causal form of (9) (ERRATA B2): ``u(t) = K1 (y_r(t + tau) - C x_p(t)) + K2 x_p(t)``;
outer law (23): ``y_r,k+1(t) = y_r,k(t) + K3 e_k(t) + K4 (e_k(t+1) - e_k(t))``, ``y_r,0 = 0``.
"""

from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import control as ct
import numpy as np

from .._validation import Matrix, as_real, choice
from .base import Law
from .causal import (Controller, UncertainLoop, augmented_controller, controller_delay, delay_free_uncertain,
                     natural_loop, plant_time_loop, predictor_controller)
from .closedloop import time_varying_loop
from .filtered import FilteredLearning
from .labels import learnt_label
from .composite import Composite, observer_term
from .repetitive import RepetitiveProcess, loop_repetitive_process, repetitive_process

__all__ = ["InnerLaw", "IndirectLaw", "MODELS", "STRUCTURES"]

#: The two forms of every closed loop: the loop that runs, and the paper's delay-free model.
MODELS = ("causal", "delay_free")
#: How an inner law handles the delay: the paper's observer of x with a tau-step predictor, or an
#: observer of the delayed plant's whole state [x; u(t-tau) .. u(t-1)] (designed on the delayed plant).
STRUCTURES = ("predictor", "augmented")


def _with_delay(process: Any, delay: int | None) -> Any:
    """The process with the plant's delay ``delay`` (itself for None or its own)."""
    from .causal import plant_delay

    d = plant_delay(process, delay)
    return process if d == process.tau else replace(process, tau=d, tau_range=(d, d))


@dataclass(frozen=True, eq=False)
class InnerLaw(Law):
    """The inner loop of the indirect scheme: observer gain ``L`` and feedback ``K1, K2`` (Theorem 1).

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> inner = ilc.cases.paper_gains(2, "indirect").inner
    >>> cl = inner.closed_loop(proc)          # the causal loop: plant, input register, observer
    >>> cl.nstates, cl.ninputs, cl.noutputs
    (8, 2, 2)
    """

    L: Matrix
    K1: Matrix
    K2: Matrix
    source: str = field(default="", compare=False, kw_only=True)
    structure: str = field(default="predictor", kw_only=True)
    tau: int | None = field(default=None, kw_only=True)

    KIND: ClassVar[str] = "inner"
    GAINS: ClassVar[tuple[str, ...]] = ("L", "K1", "K2")
    COLUMNS: ClassVar[tuple[str, ...]] = ("L",)

    def __post_init__(self) -> None:
        choice("structure", self.structure, STRUCTURES)
        self._validate_gains()

    @property
    def augmented(self) -> bool:
        return self.structure == "augmented"

    def to_dict(self) -> dict[str, Any]:
        """A plain, JSON-ready dictionary, the structure included; :func:`law_from_dict` reads it back."""
        return {**super().to_dict(), "structure": self.structure}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        law: Any = super().from_dict(data)
        structure = data.get("structure", "predictor")
        # the structure decides the observer's size: an augmented law read back as a predictor one
        # would not fit its process
        return law if structure == law.structure else replace(law, structure=structure)

    def shapes(self, process: Any) -> dict[str, tuple[int, int]]:
        n, m, p = process.n_states, process.n_inputs, process.n_outputs
        N = n + self.design_tau(process) * m if self.augmented else n    # the observer's state
        return {"L": (N, p), "K1": (m, p), "K2": (m, N)}

    def _paper_model(self, what: str) -> None:
        if self.augmented:
            raise ValueError(f"{what}: this law has the augmented structure, designed on the delayed plant;"
                             " it has no delay-free model (use model='causal')")

    def Ktilde(self, C: np.ndarray) -> np.ndarray:
        """``K~ = [K2 - K1 C, -K1 C]`` of (13)."""
        return np.hstack([self.K2 - self.K1 @ C, -self.K1 @ C])

    def Ltilde(self, C: np.ndarray) -> np.ndarray:
        """``L~ = [[0, L C], [0, -L C]]`` of (13)."""
        return observer_term(self.L, C)

    def A_hat(self, process: Any, kappa: float | np.ndarray = 0.0) -> np.ndarray:
        """``A_hat`` of (11)/(12) at a frozen ``Delta = kappa I`` (or a full Delta matrix)."""
        self._paper_model("A_hat")
        self.check(process)
        c = Composite.of(process, process.radius)
        return c.closed_loop_A(self.Ktilde(process.C), self.Ltilde(process.C), kappa)

    def disturbance_loop(self, process: Any, kappa: float | np.ndarray = 0.0) -> ct.StateSpace:
        """The inner loop (12), ``d -> e_r``, at a frozen ``Delta = kappa I``: what Theorem 1 certifies.

        For the augmented structure: the loop that runs, from ``d`` to ``e_r = -y``.

        Examples
        --------
        >>> import control as ct, ilc_control as ilc
        >>> g = ilc.cases.paper_gains(2, "indirect")
        >>> sys = g.disturbance_loop(ilc.cases.injection_molding())
        >>> round(float(ct.norm(sys, "inf")), 3)   # the paper's "gamma_c = 5.2622e-5" loop
        3.591
        """
        if self.augmented:      # the loop that runs is the one its Theorem 1 certified
            return self.causal_disturbance_loop(process, kappa)
        c = Composite.of(process, process.radius)
        return ct.ss(self.A_hat(process, kappa), c.Bdh, -c.Ct, np.zeros((c.p, c.nd)), process.plant.dt,
                     inputs=[f"d[{i}]" for i in range(c.nd)], outputs=[f"e_r[{i}]" for i in range(c.p)],
                     name="inner loop (12), d -> e_r")

    def causal_disturbance_loop(self, process: Any, kappa: float | np.ndarray = 0.0) -> ct.StateSpace:
        """The loop that runs, from ``d`` to ``e_r = -y`` (set-point 0), at a frozen Delta."""
        loop = self.uncertain_loop(process)
        return ct.ss(loop.A_at(kappa), loop.Bd, -loop.C, np.zeros((loop.C.shape[0], loop.Bd.shape[1])),
                     process.plant.dt, inputs=[f"d[{i}]" for i in range(loop.Bd.shape[1])],
                     outputs=[f"e_r[{i}]" for i in range(loop.C.shape[0])], name="causal inner loop, d -> e_r")

    def closed_loop(self, process: Any, model: str = "causal", *, delay: int | None = None) -> ct.StateSpace:
        """The nominal inner loop as a ``control.StateSpace``, inputs ``[y_r; d]``, outputs ``[y; u(t-tau)]``
        (labelled ``y_r(t+tau)[i]`` where the loop reads the set-point ahead, :mod:`~ilc_control.laws.labels`).

        ``model="causal"``: the loop that runs, on a plant with the delay ``delay`` (default the
        process's nominal ``tau``) under the law's controller, built for :attr:`tau` (states
        ``[x; u(t-tau) .. u(t-1); xh]``, the set-point input read tau samples ahead);
        ``"delay_free"``: the paper's model (11).
        """
        choice("model", model, MODELS)
        return self.uncertain_loop(process, model, delay=delay).statespace(0.0, with_input=True)

    def controller(self, process: Any) -> Controller:
        """The law as a controller of the delayed plant.

        Predictor structure: observer of x, predictor, ``u = K1 w + (K2 - K1 C) x_p``;
        augmented structure: observer of ``[x; r]``, ``u = K1 (w - y) + K2 xh_a``.
        """
        self.check(process)
        tau = self.design_tau(process)
        if self.augmented:
            return augmented_controller(process, self.L, self.K1, self.K2, tau)
        return predictor_controller(process, self.L, self.K1, self.K2 - self.K1 @ process.C, tau)

    def uncertain_loop(self, process: Any, model: str = "causal", frame: str = "natural", *,
                       delay: int | None = None) -> UncertainLoop:
        """The inner loop with its uncertainty, for certificates (see :mod:`ilc_control.laws.causal`).

        ``model="causal"``: the loop that runs, in the states that exist (``frame="natural"``)
        or at plant time (``frame="plant"``, input ``y_r(t)``); ``"delay_free"``: the paper's (11).
        ``delay``: the plant's true delay (default the process's nominal ``tau``); the controller
        is the law's, built for :attr:`tau`.
        """
        choice("model", model, MODELS)
        choice("frame", frame, ("natural", "plant"))
        if model == "delay_free":
            self._paper_model("model='delay_free'")
            self.check(process)
            return delay_free_uncertain(process, self.Ktilde(process.C), self.Ltilde(process.C), self.K1,
                                        name="delay-free closed loop (11)", w_name="y_r")
        ctrl = self.controller(process)
        if frame == "plant":
            return plant_time_loop(_with_delay(process, delay), ctrl, w_name="y_r")
        return natural_loop(process, ctrl, w_name=learnt_label("y_r", controller_delay(process, ctrl)),
                            ctrl_name="xh_a" if self.augmented else "xh", delay=delay)

    def time_varying(self, process: Any, kappa: np.ndarray) -> ct.NonlinearIOSystem:
        """The causal loop on the uncertain plant for one realisation ``kappa(t)``, as a ``ct.nlsys``.

        Its input ``w`` is ``K1 y_r(t + tau)``.
        """
        self._paper_model("time_varying")
        self.check(process)
        return time_varying_loop(process, self.L, self.K2 - self.K1 @ process.C, kappa)


@dataclass(frozen=True, eq=False)
class IndirectLaw(FilteredLearning, InnerLaw):
    """The whole indirect scheme: the inner law and the PD set-point law (23).

    Examples
    --------
    >>> import ilc_control as ilc
    >>> g = ilc.IndirectLaw(L=[1.3762, -0.9085], K1=1.0637, K2=[-0.0048, -0.5203], K3=0.7335, K4=0.5930)
    >>> g.K   # K = K3 - K4, the coefficient of e_k(t-1) in (25)
    array([[0.1405]])
    >>> g.repetitive_form(ilc.cases.injection_molding()).Xi.shape
    (6, 6)
    """

    K3: Matrix
    K4: Matrix
    #: the learning filter: the pole ``q`` of a first-order low-pass run forward, then backward (zero
    #: phase, ``Q = F^T F``) over the updated set-point profile; 0: none (the paper's law (23))
    filter_pole: float = field(default=0.0, kw_only=True)
    #: the learning lead: the update reads ``e_k(t + lead)`` and ``e_k(t + lead + 1)``; 0: (23)'s own
    error_lead: int = field(default=0, kw_only=True)

    KIND: ClassVar[str] = "indirect"
    GAINS: ClassVar[tuple[str, ...]] = ("L", "K1", "K2", "K3", "K4")

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_filter()

    def shapes(self, process: Any) -> dict[str, tuple[int, int]]:
        p = process.n_outputs
        return {**super().shapes(process), "K3": (p, p), "K4": (p, p)}

    @property
    def K(self) -> np.ndarray:
        """``K3 - K4``."""
        return self.K3 - self.K4

    @property
    def learning_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """``(K, K4)``: the set-point change is ``K e_k(t) + K4 e_k(t + 1)`` (the PD law (23) alone)."""
        self._pd_only("learning_gains")
        return self.K, self.K4

    @property
    def inner(self) -> InnerLaw:
        """The inner law alone (``L, K1, K2``)."""
        return InnerLaw(self.L, self.K1, self.K2, source=self.source, structure=self.structure, tau=self.tau)

    def repetitive_form(self, process: Any, kappa: float = 0.0, model: str = "delay_free") -> RepetitiveProcess:
        """The repetitive process (28) at a frozen ``Delta = kappa I``.

        ``model="delay_free"`` (default): the paper's, built on (11); ``"causal"``: the loop that
        runs, at plant time (exact for a Delta repeated on every trial).
        """
        kappa = as_real("kappa", kappa)
        choice("model", model, MODELS)
        self._pd_only("repetitive_form")
        if model == "causal":
            return loop_repetitive_process(self.uncertain_loop(process, "causal", "plant"), self.K, self.K4, kappa)
        self._paper_model("repetitive_form")
        c = Composite.of(process, process.radius)
        Bh = c.B1_at(kappa) @ self.K1
        return repetitive_process(c, self.A_hat(process, kappa), Bh @ self.K, Bh @ self.K4, kappa)

    def lifted_map(self, process: Any, kappa: float = 0.0) -> np.ndarray:
        """The trial-to-trial error map over one finite trial as a matrix, ``e_k+1 = G_T e_k``."""
        return self.repetitive_form(process, kappa).lifted(process.samples)
