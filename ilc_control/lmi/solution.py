"""What a solved LMI program returns: the values, and their certificate re-checked in numpy."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Certificate", "LMISolution"]


@dataclass(frozen=True)
class Certificate:
    """An LMI solution re-evaluated in numpy, independently of the solver.

    Attributes
    ----------
    max_eigenvalues : dict
        Per constraint: largest eigenvalue of ``M`` for ``M < 0`` constraints, and of
        ``-X`` for ``X > 0`` constraints (so negative is good for both).
    margin : float
        The strict margin the final solve imposed (``M <= -margin I``).
    holds : bool
        Every value is ``<= -margin / 2`` and every bound holds.
    """

    max_eigenvalues: dict
    margin: float
    bounds_ok: bool
    holds: bool

    @property
    def worst(self) -> float:
        """The largest (least negative) of ``max_eigenvalues``."""
        return max(self.max_eigenvalues.values())

    def to_dict(self) -> dict:
        """Plain numbers, for JSON."""
        return {"holds": self.holds, "margin": self.margin, "worst_max_eigenvalue": self.worst,
                "max_eigenvalues": dict(self.max_eigenvalues), "bounds_ok": self.bounds_ok}

    def __str__(self):
        state = "holds" if self.holds else "FAILS"
        return (f"certificate {state}: worst max eigenvalue {self.worst:.3e}"
                f" (needs <= {-self.margin / 2:.3e}), bounds {'ok' if self.bounds_ok else 'violated'}")


@dataclass(frozen=True)
class LMISolution:
    """Values of the variables at the certified solution, with how they were obtained."""

    values: dict
    objective: float | None
    status: str
    certificate: Certificate
    build_time: float
    solve_time: float
    stages: tuple = field(default=())

    def __getattr__(self, name):
        try:
            return self.__dict__["values"][name]
        except KeyError:
            raise AttributeError(name) from None
