"""What every ILC law shares: validated gain matrices, shape checks against a process, plain-dict form.

A law is frozen data (its gain matrices, read-only) plus the methods that turn it into
the systems the rest of the toolbox works with; the subclasses add those methods.
Anything that carries a law (a design result, with a ``.law`` attribute) can stand in
for it: :func:`as_law` is the one place that unwraps it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from .._validation import as_int, as_matrix
from ..exceptions import DimensionError

__all__ = ["Law", "as_law", "law_from_dict"]


def gain_matrix(name: str, value: Any, *, column: bool = False) -> np.ndarray:
    """A finite read-only gain matrix; with ``column`` a 1-D value is a column (an observer gain)."""
    if column:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            arr = None          # as_matrix says what was wrong
        if arr is not None and arr.ndim == 1:
            value = arr.reshape(-1, 1)
    return as_matrix(name, value)


def check_shape(name: str, arr: np.ndarray, shape: tuple[int, int]) -> None:
    if arr.shape != shape:
        raise DimensionError(f"{name}: expected shape {shape} for this process, got {arr.shape}")


class Law(ABC):
    """Base class of the law objects. Subclasses are frozen dataclasses.

    ``GAINS`` names the gain matrices in order, ``COLUMNS`` those that are observer
    gains (a 1-D value is a column), ``KIND`` the law's name in dictionaries.

    ``tau`` is the input delay the law was designed for: its predictor (or its augmented
    observer) and its learning lead use it, whatever delay the plant it runs on really has. A
    law designed on the loop that runs carries the delay of its design; ``tau=None`` marks gains
    designed on a delay-free model (the paper's route, and the published gains), which take the
    nominal delay ``process.tau`` of the process they are used with. :meth:`with_tau` binds
    such gains to a delay explicitly.
    """

    KIND: ClassVar[str] = ""
    GAINS: ClassVar[tuple[str, ...]] = ()
    COLUMNS: ClassVar[tuple[str, ...]] = ()
    _registry: ClassVar[dict[str, type[Law]]] = {}
    source: str
    tau: int | None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.KIND:
            Law._registry[cls.KIND] = cls

    def _validate_gains(self) -> None:
        if self.tau is not None:
            object.__setattr__(self, "tau", as_int("tau", self.tau, minimum=0))
        for name in self.GAINS:
            object.__setattr__(self, name, gain_matrix(name, getattr(self, name), column=name in self.COLUMNS))

    def __eq__(self, other: object) -> bool:
        # Arrays make the dataclass equality ambiguous: compare gain by gain.
        if type(other) is not type(self):
            return NotImplemented
        return self.tau == other.tau and all(np.array_equal(getattr(self, n), getattr(other, n))
                                             for n in self.GAINS)

    __hash__ = object.__hash__

    @abstractmethod
    def shapes(self, process: Any) -> dict[str, tuple[int, int]]:
        """The shape each gain must have for ``process``."""

    def design_tau(self, process: Any) -> int:
        """The delay the law's controller is built for: its own ``tau``, or for gains designed on a
        delay-free model (``tau=None``) the process's nominal delay."""
        return process.tau if self.tau is None else self.tau

    def with_tau(self, tau: int | None) -> Any:
        """The same gains designed for (or used with) the delay ``tau``: the predictor, observer
        and learning lead of that length (``None``: take the process's nominal delay)."""
        import dataclasses

        return dataclasses.replace(self, tau=tau)  # type: ignore[type-var]

    def check(self, process: Any) -> Law:
        """Raise :class:`DimensionError` unless every gain fits ``process``; returns the law."""
        from ..model import BatchProcess

        if not isinstance(process, BatchProcess):
            raise TypeError(f"process: expected a BatchProcess, got {type(process).__name__}")
        for name, shape in self.shapes(process).items():
            check_shape(name, getattr(self, name), shape)
        return self

    def gains_dict(self) -> dict[str, list]:
        """The gain matrices as nested lists, in the order of ``GAINS``."""
        return {name: np.asarray(getattr(self, name)).tolist() for name in self.GAINS}

    def to_dict(self) -> dict[str, Any]:
        """A plain, JSON-ready dictionary; :func:`law_from_dict` reads it back."""
        return {"law": self.KIND, **self.gains_dict(), "source": self.source, "tau": self.tau}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Law:
        """The law written by :meth:`to_dict`."""
        if not isinstance(data, dict):
            raise TypeError(f"data: expected a dict, got {type(data).__name__}")
        if data.get("law") != cls.KIND:
            raise ValueError(f"data: expected law {cls.KIND!r}, got {data.get('law')!r}")
        missing = [n for n in cls.GAINS if n not in data]
        if missing:
            raise ValueError(f"data: missing gains {', '.join(missing)} for the {cls.KIND} law")
        kwargs: dict[str, Any] = {n: data[n] for n in cls.GAINS}
        kwargs["source"] = str(data.get("source", ""))
        kwargs["tau"] = data.get("tau")     # absent in laws saved before the design delay was kept
        return cls(**kwargs)


def law_from_dict(data: dict[str, Any]) -> Law:
    """Rebuild any law from its :meth:`Law.to_dict` form.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> g = ilc.cases.paper_gains(1, "direct")
    >>> ilc.law_from_dict(g.to_dict()) == g
    True
    """
    if not isinstance(data, dict):
        raise TypeError(f"data: expected a dict, got {type(data).__name__}")
    kind = data.get("law")
    if kind not in Law._registry:
        raise ValueError(f"data['law']: expected one of {', '.join(map(repr, Law._registry))}, got {kind!r}")
    return Law._registry[kind].from_dict(data)


def as_law(obj: Any, kinds: type | tuple[type, ...], name: str = "gains") -> Any:
    """``obj`` itself if it is one of ``kinds``, or the law a design result carries (a ``Design``, a
    ``JointDesign``, a ``CoDesign``: each exposes ``.law``)."""
    law = obj
    for _ in range(3):
        if isinstance(law, Law):
            break
        law = getattr(law, "law", law)
    if not isinstance(law, kinds):
        kinds = kinds if isinstance(kinds, tuple) else (kinds,)
        names = " or ".join(k.__name__ for k in kinds)
        raise TypeError(f"{name}: expected {names} (or a design result carrying one), got {type(obj).__name__}")
    return law
