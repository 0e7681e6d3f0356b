"""Pictures of ILC results (matplotlib only; imported on demand, never by ``import ilc_control``).

Every plotting function, and every ``.plot()`` method of the toolbox's results, returns a
:class:`control.ControlPlot`, as python-control's own plots do: ``.figure``, ``.axes`` (a 2-D array
of ``Axes``; ``.axes[0, 0]`` for a one-panel plot), ``.lines`` (per panel) and ``.legend``. They
never change rcParams.
"""

from __future__ import annotations

from typing import Any

import control as ct
import matplotlib.pyplot as plt
from matplotlib.ticker import MaxNLocator
import numpy as np

__all__ = ["plot_result", "plot_rms", "plot_trials", "plot_sweep", "control_plot"]


def control_plot(axes: Any, figure: Any = None) -> ct.ControlPlot:
    """A :class:`control.ControlPlot` of drawn panels: ``axes`` one ``Axes`` or a 2-D array of them."""
    axes = np.atleast_2d(np.array(axes, dtype=object))
    lines = np.empty(axes.shape, dtype=object)
    legend = np.empty(axes.shape, dtype=object)
    for idx, ax in np.ndenumerate(axes):
        lines[idx] = list(ax.get_lines())
        legend[idx] = ax.get_legend()
    return ct.ControlPlot(lines, axes, figure if figure is not None else axes[0, 0].figure,
                          legend[0, 0] if legend.size == 1 else legend)


def plot_rms(results: Any, *, ax: Any = None, labels: list[str] | None = None, threshold: float | None = None,
             logy: bool = True, unit: str | None = None) -> Any:
    """The RMS tracking error of each trial (the paper's (57)) against the trial number, for one or
    several results; ``unit`` is the output's (e.g. ``"bar"``), written on the axis.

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
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))     # trials are counted, not measured
    ax.set_ylabel("RMS tracking error" + (f" [{unit}]" if unit else ""))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return control_plot(ax)


def _default_trials(result):
    if result.keep != "all":
        return list(result.kept_trials)
    return sorted({k for k in (0, 1, 2, 3) if k < result.trials} | {result.trials - 1})


def plot_trials(result: Any, *, signal: str = "outputs", trials: list[int] | None = None, realisation: int = 0,
                ax: Any = None, title: str | None = None, unit: str | None = None) -> Any:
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
    ax.set_xlabel("sample t (samples within the trial)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel(label + (f" [{unit}]" if unit else ""))
    ax.set_title(title or f"{result.law} ILC, tau={result.tau}, uncertainty: {result.uncertainty}",
                 fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return control_plot(ax)


def plot_result(result: Any, *, trials: list[int] | None = None, realisation: int = 0,
                figure: Any = None, unit: str | None = None) -> Any:
    """Two panels: RMS against trial, and outputs of selected trials against the reference (the RMS
    alone for a run made with ``keep="rms"``).

    Parameters
    ----------
    result : TrialResult
    trials : sequence of int, optional
        Trials whose outputs are drawn (default: 0, 1, 2, 3 and the last).
    realisation : int
        Which realisation to draw the outputs of, when there are several.
    unit : str, optional
        The output's unit (``"bar"`` for a nozzle pressure), written on both axes.

    Returns
    -------
    control.ControlPlot
        ``.axes`` of shape (1, 2), or (1, 1) for the RMS alone.
    """
    if result.keep == "rms":        # no signal kept: the RMS panel alone
        fig = figure or plt.figure(figsize=(6, 4), layout="constrained")
        ax = fig.subplots()
        plot_rms(result, ax=ax, unit=unit)
        return control_plot(ax, fig)
    fig = figure or plt.figure(figsize=(11, 4), layout="constrained")
    ax_rms, ax_y = fig.subplots(1, 2)
    plot_rms(result, ax=ax_rms, unit=unit)
    plot_trials(result, trials=trials, realisation=realisation, ax=ax_y, unit=unit)
    return control_plot([[ax_rms, ax_y]], fig)


def _sweep_grid(records, measure, x, y):
    xs = sorted({r[x] for r in records})
    ys = sorted({r[y] for r in records})
    grid = np.full((len(ys), len(xs)), np.nan)
    for r in records:
        v = r.get(measure)
        if v is not None:
            grid[ys.index(r[y]), xs.index(r[x])] = float(v)
    return np.array(xs, dtype=float), np.array(ys, dtype=float), grid


def plot_sweep(result: Any, measures: Any = ("certified", "rms_final_mean"), *, x: str = "tau", y: str = "radius",
               where: dict | None = None, figure: Any = None) -> Any:
    """Heat maps of sweep measures over two swept parameters: one row per measure, one column per law.

    Boolean measures (``certified``, ``converged``) are drawn 0/1, RMS on a log scale. With ``y="radius"``
    the full-information bound (``stabilisability_radius``, the largest radius any causal law can be
    certified for) is drawn over each map as a line. Parameters swept besides ``x``, ``y`` and the law
    are fixed with ``where={"disturbance": "repetitive", ...}``.
    """
    from matplotlib.colors import ListedColormap, LogNorm

    if isinstance(measures, str):
        measures = (measures,)
    records = [r for r in result.records if all(r.get(k) == v for k, v in (where or {}).items())]
    if not records:
        raise ValueError(f"where: no record matches {where!r}")
    for name in (x, y):
        if name not in records[0]:
            raise ValueError(f"{name}: not a swept parameter (the records have {', '.join(records[0])})")
    fixed = [k for k in result.sweep.points[0].params if k not in (x, y, "law")]
    loose = [k for k in fixed if len({r[k] for r in records}) > 1]
    if loose:
        raise ValueError(f"where: {', '.join(loose)} take several values; fix them, e.g. where={{{loose[0]!r}: ...}}")
    laws = [law for law in result.sweep.laws if any(r["law"] == law for r in records)]
    fig = figure or plt.figure(figsize=(5.5 * len(laws), 3.8 * len(measures)), layout="constrained")
    axes = np.atleast_2d(fig.subplots(len(measures), len(laws), squeeze=False))
    for i, measure in enumerate(measures):
        for j, law in enumerate(laws):
            ax = axes[i, j]
            rows = [r for r in records if r["law"] == law]
            xs, ys, grid = _sweep_grid(rows, measure, x, y)
            logscale = "rms" in measure and np.any(grid > 0)
            norm = LogNorm(vmin=np.nanmin(grid[grid > 0]), vmax=np.nanmax(grid)) if logscale else None
            # no value (grey): the point has no design, or did not simulate. A yes/no measure gets two
            # colours and a key that says which is which, not a colour scale between them
            boolean = not logscale and set(np.unique(grid[~np.isnan(grid)])) <= {0.0, 1.0}
            cmap = (ListedColormap(["#d7301f", "#1a9850"]) if boolean else
                    plt.get_cmap("viridis_r" if logscale else "RdYlGn")).with_extremes(bad="lightgrey")
            mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(grid), shading="nearest", norm=norm, cmap=cmap,
                                 vmin=None if logscale else 0, vmax=None if logscale else 1)
            bar = fig.colorbar(mesh, ax=ax, label=measure)
            if boolean:
                bar.set_ticks([0.25, 0.75], labels=[f"not {measure}", measure])
            # the swept values themselves on the axes: each cell is one point of the grid
            ax.set_xticks(xs, [f"{v:g}" for v in xs])
            ax.set_yticks(ys, [f"{v:g}" for v in ys])
            if y == "radius":
                bound = {r[x]: r["stabilisability_radius"] for r in rows if r.get("stabilisability_radius")}
                if bound:
                    bx = sorted(bound)
                    half = 0.5 * np.ptp(ys) / max(len(ys) - 1, 1) if len(ys) > 1 else 0.5 * ys[0]
                    top = ys.max() + half
                    ax.plot(bx, [bound[b] for b in bx], "k-", marker="o", ms=3, lw=1.5,
                            label="full-information bound")
                    for b in bx:        # a bound above the map is written at its top edge, not lost
                        if bound[b] > top:
                            ax.annotate(f"{bound[b]:.2g}\u2191", (b, top), xytext=(0, -4), textcoords="offset points",
                                        ha="center", va="top", fontsize="small")
                    ax.set_ylim(ys.min() - half, top)
                    ax.legend(loc="lower left", fontsize="small")
            grey = " (grey: no design)" if np.isnan(grid).any() else ""
            ax.set(xlabel=x, ylabel=y, title=f"{law}: {measure}{grey}")
    return control_plot(axes, fig)
