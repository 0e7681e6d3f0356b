"""Pictures of ILC results (matplotlib only; imported on demand, never by ``import ilc_control``).

Functions take result objects and return the figure; they never change rcParams.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_result", "plot_rms", "plot_trials"]


def plot_rms(results: Any, *, ax: Any = None, labels: list[str] | None = None, threshold: float | None = None,
             logy: bool = True) -> Any:
    """RMS (57) against trial number for one or several results.

    With several realisations the mean is drawn, and the band between the
    smallest and largest RMS is shaded.
    """
    if not isinstance(results, (list, tuple)):
        results = [results]
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    for i, res in enumerate(results):
        label = labels[i] if labels else f"{res.law} ({res.model})"
        k = np.arange(res.trials)
        if res.multiple:
            ax.fill_between(k, res.rms.min(axis=0), res.rms.max(axis=0), alpha=0.2)
            ax.plot(k, res.rms.mean(axis=0), marker="o", ms=3, label=label + " (mean)")
        else:
            ax.plot(k, res.rms, marker="o", ms=3, label=label)
    if threshold is not None:
        ax.axhline(threshold, color="k", ls=":", lw=1, label=f"threshold {threshold:g}")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel("trial k")
    ax.set_ylabel("RMS tracking error (57)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return ax


def _default_trials(result):
    if result.keep != "all":
        return list(result.kept_trials)
    return sorted({k for k in (0, 1, 2, 3) if k < result.trials} | {result.trials - 1})


def plot_trials(result: Any, *, signal: str = "outputs", trials: list[int] | None = None, realisation: int = 0,
                ax: Any = None, title: str | None = None) -> Any:
    """One signal (``"outputs"``, ``"inputs"``, ``"setpoints"`` or ``"errors"``) of selected trials.

    Outputs are drawn against the reference.
    """
    if signal not in ("outputs", "inputs", "setpoints", "errors"):
        raise ValueError(f"signal: expected outputs, inputs, setpoints or errors, got {signal!r}")
    data = getattr(result, signal)
    if data is None:
        why = (f"the run was made with keep={result.keep!r}" if result.keep == "rms"
               else "the direct law has no set-point")
        raise ValueError(f"signal: this result has no {signal} ({why})")
    if result.multiple:
        data = data[realisation]
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    if signal == "outputs":
        ax.plot(result.time, np.atleast_2d(result.reference)[0], "k--", lw=1.5, label="reference $r_d$")
    for k in trials if trials is not None else _default_trials(result):
        index = result.kept_index(k)
        yk = data[index] if data.ndim == 2 else data[index, 0]
        ax.plot(result.time, yk, lw=1, label=f"trial {k}")
    label = {"outputs": "output y", "inputs": "input u (as applied)", "setpoints": "set-point $y_r$",
             "errors": "error e"}[signal]
    ax.set_xlabel("sample t")
    ax.set_ylabel(label)
    ax.set_title(title or f"{result.law} ILC, tau={result.tau}, uncertainty: {result.uncertainty}",
                 fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return ax


def plot_result(result: Any, *, trials: list[int] | None = None, realisation: int = 0,
                figure: Any = None) -> Any:
    """Two panels: RMS against trial, and outputs of selected trials against the reference (the RMS
    alone for a run made with ``keep="rms"``).

    Parameters
    ----------
    result : TrialResult
    trials : sequence of int, optional
        Trials whose outputs are drawn (default: 0, 1, 2, 3 and the last).
    realisation : int
        Which realisation to draw the outputs of, when there are several.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if result.keep == "rms":        # no signal kept: the RMS panel alone
        fig = figure or plt.figure(figsize=(6, 4), layout="constrained")
        plot_rms(result, ax=fig.subplots())
        return fig
    fig = figure or plt.figure(figsize=(11, 4), layout="constrained")
    ax_rms, ax_y = fig.subplots(1, 2)
    plot_rms(result, ax=ax_rms)
    plot_trials(result, trials=trials, realisation=realisation, ax=ax_y)
    return fig
