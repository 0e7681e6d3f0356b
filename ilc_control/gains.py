"""Gain sets for the two ILC laws, as validated data.

Shapes (n states, m inputs, p outputs):

* indirect (Fig. 1, laws (7), (9), (23)): ``L`` (n, p), ``K1`` (m, p),
  ``K2`` (m, n), ``K3`` and ``K4`` (p, p);
* direct (law (60)): ``Ld`` (n, p), ``Kd1`` (m, n), ``Kd2`` and ``Kd3`` (m, p).

Scalars and 1-D rows are accepted where the shape is unambiguous, so
``IndirectGains(L=[1.3762, -0.9085], K1=1.0637, ...)`` works for the case study.
"""

from dataclasses import dataclass, field

import numpy as np

from ._validation import as_matrix
from .exceptions import DimensionError

__all__ = ["IndirectGains", "DirectGains"]


def _column_or_matrix(name, value):
    arr = np.asarray(value, dtype=float)
    # A 1-D L is the observer gain of a single-output plant: a column.
    return as_matrix(name, arr.reshape(-1, 1) if arr.ndim == 1 else arr)


def _check(name, arr, shape):
    if arr.shape != shape:
        raise DimensionError(f"{name}: expected shape {shape} for this process, got {arr.shape}")


@dataclass(frozen=True)
class IndirectGains:
    """Gains of the indirect (two-loop) scheme: observer ``L``, inner law ``K1, K2``, PD ILC ``K3, K4``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> g = ilc.IndirectGains(L=[1.3762, -0.9085], K1=1.0637, K2=[-0.0048, -0.5203], K3=0.7335, K4=0.5930)
    >>> g.K   # K = K3 - K4, the coefficient of e_k(t-1) in (25)
    array([[0.1405]])
    """

    L: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    K4: np.ndarray
    source: str = field(default="", compare=False)

    def __post_init__(self):
        object.__setattr__(self, "L", _column_or_matrix("L", self.L))
        for name in ("K1", "K2", "K3", "K4"):
            object.__setattr__(self, name, as_matrix(name, getattr(self, name)))

    @property
    def K(self):
        """``K3 - K4``."""
        return self.K3 - self.K4

    def check(self, process):
        """Raise :class:`DimensionError` unless every gain fits ``process``."""
        n, m, p = process.n_states, process.n_inputs, process.n_outputs
        _check("L", self.L, (n, p))
        _check("K1", self.K1, (m, p))
        _check("K2", self.K2, (m, n))
        _check("K3", self.K3, (p, p))
        _check("K4", self.K4, (p, p))
        return self


@dataclass(frozen=True)
class DirectGains:
    """Gains of the direct-type law (60): observer ``Ld``, ``Kd1`` on the predicted state, ``Kd2, Kd3`` PD on e_k.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> g = ilc.DirectGains(Ld=[1.4021, -0.4633], Kd1=[-1.2286, -0.7253], Kd2=0.5735, Kd3=0.4089)
    >>> g.Kd1.shape, g.Ld.shape
    ((1, 2), (2, 1))
    """

    Ld: np.ndarray
    Kd1: np.ndarray
    Kd2: np.ndarray
    Kd3: np.ndarray
    source: str = field(default="", compare=False)

    def __post_init__(self):
        object.__setattr__(self, "Ld", _column_or_matrix("Ld", self.Ld))
        for name in ("Kd1", "Kd2", "Kd3"):
            object.__setattr__(self, name, as_matrix(name, getattr(self, name)))

    @property
    def Kd(self):
        """``Kd2 - Kd3``, the coefficient of e_k(t-1) in (62)."""
        return self.Kd2 - self.Kd3

    def check(self, process):
        n, m, p = process.n_states, process.n_inputs, process.n_outputs
        _check("Ld", self.Ld, (n, p))
        _check("Kd1", self.Kd1, (m, n))
        _check("Kd2", self.Kd2, (m, p))
        _check("Kd3", self.Kd3, (m, p))
        return self
