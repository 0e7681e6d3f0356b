"""Reference trajectories, the prefilter, and disturbances.

Sample ``t`` of a trial runs ``0..alpha``; ``sin(t)`` is in samples (1 rad per
sample, ERRATA C3).
"""

from __future__ import annotations

from typing import Any

import control as ct
import numpy as np
from scipy.signal import lfilter

from .._validation import as_int, as_positive_float, as_signal, choice, refuse_complex

__all__ = [
    "paper_reference",
    "prefilter",
    "apply_prefilter",
    "filtered_reference",
    "Disturbance",
    "make_disturbance",
    "DISTURBANCE_KINDS",
]

# Gf(z) = (z^-1 + z^-2) / (3 - z^-1), coefficients in ascending powers of z^-1.
_GF_NUM = np.array([0.0, 1.0, 1.0])
_GF_DEN = np.array([3.0, -1.0])


def paper_reference(alpha: int = 200) -> np.ndarray:
    """The raw reference (59) on ``t = 0..alpha`` with ``r(0) = 0``.

    ``200`` for ``0 < t <= 100``, a ramp ``200 + 5 (t - 100)`` for
    ``100 < t <= 120``, then ``300``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> r = ilc.signals.paper_reference()
    >>> r[[0, 1, 100, 110, 120, 200]]
    array([  0., 200., 200., 250., 300., 300.])
    """
    alpha = as_int("alpha", alpha, minimum=1)
    t = np.arange(alpha + 1, dtype=float)
    r = np.where(t <= 100, 200.0, np.where(t <= 120, 200.0 + 5.0 * (t - 100), 300.0))
    r[0] = 0.0
    return r


def prefilter() -> ct.TransferFunction:
    """The paper's prefilter ``Gf(z) = (z^-1 + z^-2) / (3 - z^-1)`` as a ``control.TransferFunction``.

    Its DC gain is 1, so the filtered reference settles on the raw levels.
    """
    # Multiply through by z^2: (z + 1) / (3 z^2 - z).
    return ct.tf([1.0, 1.0], [3.0, -1.0, 0.0], 1)


def apply_prefilter(signal: Any) -> np.ndarray:
    """Filter a signal through Gf from rest (samples before ``t = 0`` are 0, ERRATA C2)."""
    sig = as_signal("signal", signal, np.shape(signal)[-1])
    out = lfilter(_GF_NUM, _GF_DEN, sig, axis=-1)
    return out[0] if np.ndim(signal) == 1 else out


def filtered_reference(alpha: int = 200) -> np.ndarray:
    """The reference the case study tracks: (59) passed through Gf from rest."""
    return apply_prefilter(paper_reference(alpha))


DISTURBANCE_KINDS = ("none", "repetitive", "nonrepetitive")


class Disturbance:
    """A disturbance d_k(t): a repetitive part plus, optionally, fresh noise on every trial.

    ``d_k(t) = signal(t) + w_k(t)`` with ``w_k(t)`` uniform on ``[-bound, bound]``,
    drawn anew for every trial (and every realisation) when ``bound > 0``.

    Parameters
    ----------
    signal : array_like, shape (samples,) or (channels, samples)
        The part that is the same on every trial.
    bound : float, optional
        Half-width of the non-repetitive part (0: purely repetitive).
    label : str, optional
        Recorded in results.

    Examples
    --------
    >>> import numpy as np, ilc_control as ilc
    >>> d = ilc.signals.make_disturbance("repetitive", samples=201)
    >>> d.realise(trials=3, realisations=1).shape   # the same on every trial
    (1, 1, 1, 201)
    """

    def __init__(self, signal: Any, *, bound: float = 0.0, label: str = "custom") -> None:
        refuse_complex("disturbance", signal)
        sig = np.asarray(signal, dtype=float)
        self.signal = as_signal("disturbance", sig, sig.shape[-1] if sig.ndim else 0)
        self.bound = as_positive_float("bound", bound, allow_zero=True)
        self.label = str(label)

    @property
    def channels(self) -> int:
        return self.signal.shape[0]

    @property
    def samples(self) -> int:
        return self.signal.shape[1]

    @property
    def repetitive(self) -> bool:
        return self.bound == 0

    def realise(self, *, trials: int, realisations: int = 1, rng: Any = None) -> np.ndarray:
        """Return d as an array of shape (realisations or 1, trials or 1, channels, samples)."""
        trials = as_int("trials", trials, minimum=1)
        realisations = as_int("realisations", realisations, minimum=1)
        base = self.signal[None, None, :, :]
        if self.repetitive:
            return base.copy()
        rng = np.random.default_rng(rng)
        w = rng.uniform(-self.bound, self.bound,
                        size=(realisations, trials, self.channels, self.samples))
        w += base       # in place: one array of draws alive, not two
        return w

    def __repr__(self):
        return f"Disturbance(label={self.label!r}, channels={self.channels}, bound={self.bound})"


def make_disturbance(kind: str, *, samples: int, channels: int = 1, amplitude: float = 10.0,
                     bound: float = 5.0) -> Disturbance:
    """The paper's disturbances by name.

    ``"none"``: zero; ``"repetitive"``: ``amplitude sin(t)`` (Case 2);
    ``"nonrepetitive"``: ``amplitude sin(t) + w_k(t)``, ``w`` uniform on
    ``[-bound, bound]`` and new on every trial (Case 3). Every channel gets
    the same sinusoid.
    """
    choice("disturbance", kind, DISTURBANCE_KINDS)
    samples = as_int("samples", samples, minimum=1)
    channels = as_int("channels", channels, minimum=1)
    t = np.arange(samples, dtype=float)
    if kind == "none":
        return Disturbance(np.zeros((channels, samples)), label="none")
    sig = np.tile(amplitude * np.sin(t), (channels, 1))
    if kind == "repetitive":
        return Disturbance(sig, label=f"repetitive {amplitude:g} sin(t)")
    return Disturbance(sig, bound=bound,
                       label=f"nonrepetitive {amplitude:g} sin(t) + U[-{bound:g}, {bound:g}]")
