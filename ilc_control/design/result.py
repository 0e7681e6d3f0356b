"""One result type for every LMI design: Theorem 1, Theorems 2-4, (66)/(68)/(70)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import control as ct

from ..analysis import StabilityReport
from ..laws import Law
from ..lmi import Certificate, LMISolution

__all__ = ["Design"]


@dataclass(frozen=True, eq=False)
class Design:
    """A certified LMI design.

    A design stands in for its law everywhere a law is accepted (``ILCLoop(process, design)``,
    ``stability_along_trial(process, design)``, ``design_indirect_ilc(process, inner_design)``).

    Attributes
    ----------
    law : InnerLaw, IndirectLaw or DirectLaw
        The gains the LMI produced.
    lmi : str
        Which LMI: ``"Theorem 1 (14) corrected"``, ``"Theorem 3 (35)"``, ``"(70)"``, ...
    radius : float
        The uncertainty radius certified (0: nominal).
    gamma : float or None
        The certified level: gamma_c (Theorem 1), gamma (Theorem 4), gamma_d ((70)); None
        for the LMIs without a performance level.
    certificate : Certificate
        The LMI re-evaluated in numpy at the solution (largest eigenvalues, margin).
    checks : dict
        The independent checks (true H-infinity norm, spectral radii, stability along the
        trial over the uncertainty set, gain recovery), each True or False.
    solution : LMISolution
        The variables at the solution, the solver's status and its stages.
    closed_loop : control.StateSpace
        The system the certificate is about: the inner loop (12) ``d -> e_r`` for Theorem 1,
        the nominal trial-to-trial error map ``e_k -> e_k+1`` (of (28) or (63)) for the
        learning laws.
    disturbance : str or None
        ``"none"``, ``"repetitive"`` or ``"nonrepetitive"`` for the learning laws.
    analysis : StabilityReport or None
        Stability along the trial of the learning law (spectral and frequency tests).
    measures : dict
        Further numbers of the independent checks (``hinf_norm``, ``spectral_radius``,
        ``frozen_hinf_max``, ``recovery_error``, ``w_bound``); also readable as attributes.
    formulation : str
        ``"corrected"`` (default) or ``"as_printed"`` (Theorem 1 only, for teaching).
    warnings : tuple of str
        The warnings raised while designing (e.g. a minimum approached, not attained).
    elapsed : float
        Seconds the design took, checks included.
    """

    law: Law
    lmi: str
    radius: float
    gamma: float | None
    certificate: Certificate
    checks: dict[str, bool]
    solution: LMISolution
    closed_loop: ct.StateSpace
    disturbance: str | None = None
    analysis: StabilityReport | None = None
    measures: dict[str, float] = field(default_factory=dict)
    formulation: str = "corrected"
    warnings: tuple[str, ...] = ()
    elapsed: float = 0.0

    # A python-control StateSpace does not pickle (it holds a lambda); a design does: its systems are
    # carried as their matrices, sample time, name and signal labels, and rebuilt on loading, so that
    # designs cross process pools and can be saved.
    def __getstate__(self) -> dict[str, Any]:
        return {k: _SavedSystem.of(v) if _is_statespace(v) else v for k, v in self.__dict__.items()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v.rebuild() if isinstance(v, _SavedSystem) else v)

    def __getattr__(self, name: str) -> Any:
        # design.hinf_norm is design.measures["hinf_norm"]; design.K2 is design.law.K2
        if name.startswith("__"):
            raise AttributeError(name)
        measures = self.__dict__.get("measures", {})
        if name in measures:
            return measures[name]
        law = self.__dict__.get("law")
        if law is not None and hasattr(law, name):
            return getattr(law, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def gains(self) -> Law:
        """The law (the earlier name of :attr:`law`)."""
        return self.law

    @property
    def status(self) -> str:
        """The solver's status of the final (back-off) solve."""
        return self.solution.status

    @property
    def rho(self) -> float | None:
        """``gamma ** 2``, the variable the LMI minimises."""
        if "rho" in self.measures:     # the LMI's own variable, when the design kept it
            return self.measures["rho"]
        return None if self.gamma is None else self.gamma ** 2

    @property
    def robust(self) -> bool:
        return self.radius > 0

    @property
    def valid(self) -> bool:
        """The certificate holds and every independent check passes."""
        return self.certificate.holds and all(self.checks.values())

    def to_dict(self) -> dict[str, Any]:
        """Everything about the design as plain numbers and strings, for JSON."""
        return {"lmi": self.lmi, "law": self.law.to_dict(), "radius": self.radius, "gamma": self.gamma,
                "disturbance": self.disturbance, "formulation": self.formulation, "status": self.status,
                "certificate": self.certificate.to_dict(), "checks": dict(self.checks),
                "measures": dict(self.measures),
                "analysis": None if self.analysis is None else self.analysis.to_dict(),
                "warnings": list(self.warnings), "elapsed_s": self.elapsed}

    def __repr__(self) -> str:
        gains = ", ".join(f"{n}={getattr(self.law, n).ravel()}" for n in self.law.GAINS)
        level = "" if self.gamma is None else f", gamma={self.gamma:.6g}"
        return f"Design({self.lmi}, radius={self.radius:g}, {gains}{level}, {self.certificate})"


def _is_statespace(value: Any) -> bool:
    import sys
    ct = sys.modules.get("control")       # a design made without python-control loaded holds none
    return ct is not None and isinstance(value, ct.StateSpace)


@dataclass(frozen=True)
class _SavedSystem:
    """A ``control.StateSpace`` as plain data, for pickling."""

    A: Any
    B: Any
    C: Any
    D: Any
    dt: Any
    name: str
    inputs: list
    outputs: list
    states: list

    @classmethod
    def of(cls, sys: Any) -> "_SavedSystem":
        return cls(sys.A, sys.B, sys.C, sys.D, sys.dt, sys.name, list(sys.input_labels), list(sys.output_labels),
                   list(sys.state_labels))

    def rebuild(self) -> Any:
        import control as ct

        return ct.ss(self.A, self.B, self.C, self.D, self.dt, name=self.name, inputs=self.inputs,
                     outputs=self.outputs, states=self.states)

