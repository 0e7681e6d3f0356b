"""Norm-bounded model uncertainty (4): ``[dA dB] = D Delta [Fa Fb]``, ``||Delta|| <= radius``.

The LMIs (Lemma 1) cover every ``Delta`` with ``Delta^T Delta <= radius^2 I``.
Simulations realise the paper's structure ``Delta(t) = kappa(t) I`` with
``kappa(t)`` in ``[-radius, radius]``. How ``kappa(t)`` varies is not stated in
the paper (ERRATA C5), so it is a named mode, and every result records it:

``"none"``      no uncertainty (kappa = 0);
``"fixed"``     one constant kappa on every sample and trial;
``"repeated"``  kappa(t) uniform on [-radius, radius] per sample, the same on every trial
                (the case in which the trial-difference model (25) is exact);
``"fresh"``     kappa(t) drawn afresh on every sample of every trial.
"""

from __future__ import annotations

from typing import Any

from dataclasses import dataclass

import numpy as np

from .._validation import Matrix, as_int, as_matrix, as_positive_float, choice
from ..exceptions import DimensionError

__all__ = ["NormBoundedUncertainty", "UNCERTAINTY_MODES", "kappa_grid"]

UNCERTAINTY_MODES = ("none", "fixed", "repeated", "fresh")


def kappa_grid(radius: float, points: int = 21) -> np.ndarray:
    """Frozen ``Delta = kappa I`` values over ``[-radius, radius]``: the vertices, 0, and an even grid.

    The one grid every analysis over the uncertainty set uses. Values are rounded to 14
    decimals so that grid points and vertices that agree to round-off appear once.

    Examples
    --------
    >>> from ilc_control.model.uncertainty import kappa_grid
    >>> kappa_grid(0.5, 5).tolist()
    [-0.5, -0.25, 0.0, 0.25, 0.5]
    >>> kappa_grid(0.0).tolist()
    [0.0]
    """
    r = as_positive_float("radius", radius, allow_zero=True)
    points = as_int("points", points, minimum=2)
    if r == 0:
        return np.array([0.0])
    return np.array(sorted(set(np.round(np.concatenate([[-r, 0.0, r], np.linspace(-r, r, points)]), 14))))


@dataclass(frozen=True)
class NormBoundedUncertainty:
    """``[dA(t) dB(t)] = D Delta(t) [Fa Fb]`` with ``||Delta(t)|| <= radius``.

    Parameters
    ----------
    D : array_like, shape (n, q)
    Fa : array_like, shape (q, n)
    Fb : array_like, shape (q, m)
    radius : float, optional
        Bound on ``||Delta||`` (default 1, the paper's ``Delta^T Delta <= I``).
        The paper's case study draws ``kappa`` in [-0.5, 0.5], i.e. radius 0.5
        (ERRATA A10); a radius ``r`` is the same as replacing ``D`` by ``r D``.

    Examples
    --------
    >>> import numpy as np, ilc_control as ilc
    >>> unc = ilc.NormBoundedUncertainty(np.eye(2), [[0.08, 0], [0.08, 0]], [[0.1], [0.14]], radius=0.5)
    >>> dA, dB = unc.perturbation(0.5)
    >>> dB.ravel()
    array([0.05, 0.07])
    """

    D: Matrix
    Fa: Matrix
    Fb: Matrix
    radius: float = 1.0

    def __post_init__(self):
        D = as_matrix("D", self.D)
        n, q = D.shape
        Fa = as_matrix("Fa", self.Fa, (q, n))
        Fb = as_matrix("Fb", self.Fb, (q, None))
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "Fa", Fa)
        object.__setattr__(self, "Fb", Fb)
        object.__setattr__(self, "radius", as_positive_float("radius", self.radius, allow_zero=True))

    def check_plant(self, n: int, m: int) -> None:
        """Raise :class:`DimensionError` unless the matrices fit an n-state, m-input plant."""
        if self.D.shape[0] != n or self.Fb.shape[1] != m:
            raise DimensionError(
                f"uncertainty: expected D with {n} rows and Fb with {m} columns for this plant,"
                f" got D {self.D.shape} and Fb {self.Fb.shape}")

    @property
    def dA_unit(self) -> np.ndarray:
        """``D Fa``: the state perturbation per unit kappa (Delta = kappa I)."""
        return self.D @ self.Fa

    @property
    def dB_unit(self) -> np.ndarray:
        """``D Fb``: the input perturbation per unit kappa."""
        return self.D @ self.Fb

    def perturbation(self, delta: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dA, dB)`` for a scalar kappa (Delta = kappa I) or a full Delta matrix."""
        delta = np.asarray(delta, dtype=float)
        q = self.D.shape[1]
        if delta.ndim == 0:
            Delta = float(delta) * np.eye(q)
        elif delta.shape == (q, q):
            Delta = delta
        else:
            raise DimensionError(f"delta: expected a scalar kappa or shape ({q}, {q}), got {delta.shape}")
        if np.linalg.norm(Delta, 2) > self.radius * (1 + 1e-12):
            raise ValueError(
                f"delta: ||Delta|| = {np.linalg.norm(Delta, 2):.4g} exceeds the radius {self.radius:.4g}")
        return self.D @ Delta @ self.Fa, self.D @ Delta @ self.Fb

    def vertices(self) -> np.ndarray:
        """The kappa values at the vertices of the scalar structure: ``[-radius, radius]``."""
        return np.array([-self.radius, self.radius])

    def grid(self, points: int = 21) -> np.ndarray:
        """An even grid of frozen kappa values over ``[-radius, radius]``."""
        return kappa_grid(self.radius, points)

    def realise(self, mode: str, *, trials: int, samples: int, realisations: int = 1, kappa: float | None = None,
                rng: Any = None) -> np.ndarray:
        """Draw kappa(t) for a simulation.

        Returns
        -------
        numpy.ndarray, shape (realisations, trials or 1, samples)
            A middle axis of length 1 means the same kappa(t) on every trial.
        """
        choice("uncertainty", mode, UNCERTAINTY_MODES)
        trials = as_int("trials", trials, minimum=1)
        samples = as_int("samples", samples, minimum=1)
        realisations = as_int("realisations", realisations, minimum=1)
        if mode != "fixed" and kappa is not None:
            raise ValueError(f"kappa: only used with uncertainty='fixed', got uncertainty={mode!r}")
        if mode == "none":
            return np.zeros((realisations, 1, samples))
        if mode == "fixed":
            if kappa is None:
                raise ValueError("kappa: uncertainty='fixed' needs a kappa value")
            kappa = float(kappa)
            if not np.isfinite(kappa) or abs(kappa) > self.radius:
                raise ValueError(f"kappa: expected a value in [-{self.radius}, {self.radius}], got {kappa}")
            return np.full((realisations, 1, samples), kappa)
        rng = np.random.default_rng(rng)
        depth = 1 if mode == "repeated" else trials
        # rng.uniform(-r, r, size), bitwise (numpy computes low + (high - low) * u from the same
        # doubles u), in a third less time: the bare fill and two passes in place
        k = rng.random(size=(realisations, depth, samples))
        k *= self.radius - (-self.radius)
        k += -self.radius
        return k
