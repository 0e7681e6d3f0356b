"""The result of an ILC experiment: every trial's signals, RMS, and python-control views."""

from __future__ import annotations

import warnings
from typing import Any

from dataclasses import dataclass

import control as ct
import numpy as np

from .._validation import as_int, as_positive_float
from ..exceptions import DivergenceWarning
from ..laws.labels import applied_label
from . import metrics

#: a last-trial RMS above this many times the reference level is reported as diverged
DIVERGENCE_FACTOR = 1e6

__all__ = ["TrialResult", "kept_count"]


def kept_count(keep: str, trials: int) -> int:
    """How many trials' signals a run made with ``keep`` stores (the last ones)."""
    return {"rms": 0, "last": 1, "all": trials}[keep]


def _squeeze_channels(arr):
    # (M, K, ch, T) -> (M, K, T) when there is one channel (SISO convention).
    return arr[:, :, 0, :] if arr is not None and arr.shape[2] == 1 else arr


@dataclass(frozen=True, eq=False)
class TrialResult:
    """Signals of every trial of an ILC run.

    Arrays are ``(trial, sample)`` for a single-channel plant and
    ``(trial, channel, sample)`` otherwise; a run with ``realisations=M`` adds a
    leading axis of length M. Samples are ``t = 0..alpha``.

    A run with ``keep="last"`` stores the signals of the last trial only (their trial axis has
    length 1), ``keep="rms"`` none (``outputs``, ``inputs``, ``errors`` and ``setpoints`` are None);
    :attr:`kept_trials` says which trials the signals hold.

    Attributes
    ----------
    time : ndarray, shape (alpha + 1,)
    reference : ndarray
        The reference ``r_d(t)`` tracked.
    outputs, inputs, errors : ndarray
        ``y_k(t)``, the input as it reaches the plant ``u_k(t - tau)`` (the command
        issued tau samples earlier; the first tau were issued before the trial),
        and ``e_k(t) = r_d(t) - y_k(t)``.
    setpoints : ndarray or None
        ``y_r,k(t)`` of the indirect law (None for the direct law).
    rms : ndarray, shape (trials,) or (M, trials)
        RMS (57) per trial.
    law, model, uncertainty, disturbance : str
        What was simulated: ``"indirect"``/``"direct"``, ``"causal"``/``"delay_free"``,
        the uncertainty mode (ERRATA C5) and the disturbance label.
    kappa : ndarray or None
        The uncertainty realisation used, shape ``(M, trials or 1, alpha + 1)``; None when a
        fresh kappa was not kept (``keep`` other than ``"all"``).
    keep : {"all", "last", "rms"}
        What the run stored.
    status : str
        ``"ok"``, or for an experiment whose delay watch flagged a trial what it found
        (``"delay flagged: ..."``, ``"stopped by the delay watch: ..."``).
    """

    time: np.ndarray
    reference: np.ndarray
    outputs: np.ndarray | None
    inputs: np.ndarray | None
    setpoints: np.ndarray | None
    law: str
    model: str
    uncertainty: str
    disturbance: str
    tau: int
    kappa: np.ndarray | None
    seed: int | None
    reference_level: float
    rms: np.ndarray
    multiple: bool = False
    keep: str = "all"
    status: str = "ok"

    @classmethod
    def from_kernel(cls, *, process: Any, rms: np.ndarray, y: np.ndarray | None, u: np.ndarray | None,
                    s: np.ndarray | None, multiple: bool, **labels: Any) -> TrialResult:
        """Build from the kernel's RMS ``(M, K)`` and signals ``(M, K kept, channels, T)`` (or None)."""
        if process.n_outputs == 1:
            y, u, s = _squeeze_channels(y), _squeeze_channels(u), _squeeze_channels(s)
        if not multiple:
            rms = rms[0]
            y, u, s = (None if a is None else a[0] for a in (y, u, s))
        for a in (y, u, s, rms):
            if a is not None:
                a.setflags(write=False)
        return cls(time=np.arange(process.samples, dtype=float), reference=process.reference,
                   outputs=y, inputs=u, setpoints=s, tau=process.tau, rms=rms,
                   reference_level=process.reference_level, multiple=multiple, **labels)

    def __post_init__(self):
        diverged = self.diverged
        if np.any(diverged):
            last = np.atleast_1d(self.rms[..., -1])
            shown = "non-finite" if not np.all(np.isfinite(last)) else f"up to {float(np.max(last)):.3g}"
            warnings.warn(f"the RMS of the last trial is {shown} (bound {self.divergence_bound:.3g}) in"
                          f" {int(np.sum(diverged))} of {np.size(diverged)} realisation(s): the simulated error"
                          " grew past its bound; result.diverged marks them (whether the law diverges is for"
                          " trial_convergence to say: some loops grow by many orders of magnitude, then converge)",
                          DivergenceWarning, stacklevel=4)

    @property
    def divergence_bound(self) -> float:
        """``1e6`` times the reference level (at least 1e6): an RMS above it is reported as diverged."""
        return DIVERGENCE_FACTOR * max(self.reference_level, 1.0)

    @property
    def diverged(self) -> np.ndarray | bool:
        """Per realisation (a bool for one run): the last trial's RMS is non-finite or above
        :attr:`divergence_bound`."""
        last = self.rms[..., -1]
        with np.errstate(invalid="ignore"):
            out = ~np.isfinite(last) | (last > self.divergence_bound)
        return bool(out) if np.ndim(out) == 0 else out

    @property
    def errors(self) -> np.ndarray | None:
        """``e_k(t) = r_d(t) - y_k(t)`` of the kept trials, computed on access (it is as large as the outputs)."""
        return None if self.outputs is None else self.reference - self.outputs

    @property
    def kept_trials(self) -> tuple[int, ...]:
        """The trials whose signals the result holds, in the order of their axis."""
        return tuple(range(self.trials - kept_count(self.keep, self.trials), self.trials))

    def kept_index(self, trial: int) -> int:
        """Position of ``trial`` (negative counts from the end) on the trial axis of the kept signals."""
        trial = as_int("trial", trial)
        if not -self.trials <= trial < self.trials:
            raise IndexError(f"trial: expected 0..{self.trials - 1}, got {trial}")
        trial %= self.trials
        kept = self.kept_trials
        if trial not in kept:
            shown = "no trial's signals" if not kept else f"the signals of trial {kept[0]} only"
            raise IndexError(f"trial: this run was made with keep={self.keep!r} and holds {shown}, got trial"
                             f" {trial}; run with keep='all' to see every trial")
        return kept.index(trial)

    @property
    def trials(self) -> int:
        return self.rms.shape[-1]

    @property
    def realisations(self) -> int:
        return self.rms.shape[0] if self.multiple else 1

    def trials_to(self, threshold: float, *, relative: bool = False, sustained: bool = False,
                  each: bool = False) -> int | None | list[int | None]:
        """First trial whose RMS is below ``threshold``; None if it never is.

        ``relative=True`` reads the threshold as a fraction of the reference level
        (its largest absolute value): ``trials_to(1e-3, relative=True)`` is the
        paper's "0.1 % of the reference" criterion. With several realisations the question is
        about the mean RMS over them (as ``results.json`` and the sweeps report it); ``each=True``
        asks it of every realisation, and returns a list (one entry for a single run).
        """
        thr = as_positive_float("threshold", threshold) * (self.reference_level if relative else 1.0)
        if not isinstance(each, bool):
            raise TypeError(f"each: expected True or False, got {each!r}")
        rms = np.atleast_2d(self.rms)
        if each:
            found = metrics.trials_to(rms, thr, sustained=sustained)
            assert isinstance(found, list)
            return found
        return metrics.trials_to(rms.mean(axis=0), thr, sustained=sustained)

    def response(self, trial: int, realisation: int | None = None) -> TrialResponse:
        """One trial as a :class:`TrialResponse`, a ``control.TimeResponseData`` (outputs ``y[i]``, inputs
        as they reach the plant, ``u(t-tau)[i]``: the labels of :mod:`ilc_control.laws.labels`) that also
        carries the reference ``r[i]``; the trial must be one the run kept (:attr:`kept_trials`)."""
        index = self.kept_index(trial)
        assert self.outputs is not None and self.inputs is not None
        if self.multiple:
            realisation = 0 if realisation is None else as_int("realisation", realisation)
            if not 0 <= realisation < self.realisations:
                raise IndexError(f"realisation: expected 0..{self.realisations - 1}, got {realisation}")
            y, u = self.outputs[realisation, index], self.inputs[realisation, index]
        else:
            if realisation not in (None, 0):
                raise IndexError(f"realisation: this run has a single realisation, got {realisation}")
            y, u = self.outputs[index], self.inputs[index]
        y, u = np.atleast_2d(y), np.atleast_2d(u)
        return TrialResponse(
            self.time, y, inputs=u, reference=np.atleast_2d(self.reference),
            output_labels=[f"y[{i}]" for i in range(y.shape[0])],
            input_labels=[f"{applied_label(self.tau)}[{i}]" for i in range(u.shape[0])],
            title=f"{self.law} ILC, trial {trial}", sysname=f"{self.law} ILC ({self.model})",
            issiso=y.shape[0] == 1 and u.shape[0] == 1)

    def plot(self, **kwargs: Any) -> Any:
        """RMS against trial and outputs against the reference: a :class:`control.ControlPlot`; see
        :func:`ilc_control.plot.plot_result`."""
        from ..plot import plot_result  # matplotlib only when a picture is asked for
        return plot_result(self, **kwargs)


class TrialResponse(ct.TimeResponseData):
    """One trial's signals: a ``control.TimeResponseData`` (``outputs``, ``inputs`` and everything
    python-control does with them) with the reference it tracked.

    Attributes
    ----------
    reference : ndarray
        ``r[i](t)``, shaped as :attr:`outputs` (squeezed the same way for a single channel).
    reference_labels : list of str
        ``["r[0]", ...]``, the output labels' counterparts.
    error : ndarray
        ``reference - outputs``.
    """

    def __init__(self, time: Any, outputs: Any, *, reference: Any, **kwargs: Any) -> None:
        super().__init__(time, outputs, **kwargs)
        self._reference = np.asarray(reference, dtype=float).reshape(np.shape(self.y))
        self.reference_labels = [f"r[{i}]" for i in range(len(self._reference))]

    @property
    def reference(self) -> np.ndarray:
        return self._reference[0] if self.issiso and self.squeeze is not False else self._reference

    @property
    def error(self) -> np.ndarray:
        return self.reference - np.asarray(self.outputs)

    def to_pandas(self) -> Any:
        """python-control's data frame (time, inputs, outputs) with the reference's columns."""
        frame = super().to_pandas()
        for i, name in enumerate(self.reference_labels):
            frame[name] = self._reference[i]
        return frame

    def plot(self, *args: Any, **kwargs: Any) -> Any:
        """python-control's time-response plot, the reference drawn dashed on each output's axes."""
        cplt = super().plot(*args, **kwargs)
        axes = np.atleast_2d(cplt.axes)
        for i, name in enumerate(self.reference_labels):
            ax = next((a for a in axes.ravel() if self.output_labels[i] in a.get_ylabel()), None)
            if ax is not None:
                ax.plot(self.time, self._reference[i], "k--", linewidth=1, label=name)
        return cplt
