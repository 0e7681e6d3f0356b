"""The reproduction's figures: the equivalents of the paper's Figs. 2-14, and two more.

Each figure says in its title which gains (the paper's or the corrected-LMI design),
which delay, which uncertainty mode and which disturbance it shows. Figures are built
on ``matplotlib.figure.Figure`` objects, never through pyplot's global state.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np
from matplotlib.figure import Figure

from ..plot import plot_rms, plot_trials
from .specs import FIGURE_MODE, SimSpec

__all__ = ["write_figures", "start_figures", "finish_figures"]


def numbered(name: str, caption: str) -> str:
    """The caption with its figure's number from the file name (``fig08_...``): the paper's Figs. 2-14,
    and beyond them the toolbox's own, said as such."""
    if caption.startswith("Fig. "):
        return caption
    number = int(name[3:5])
    return f"Fig. {number}: {caption}" if number <= 14 else f"Fig. {number} (not in the paper): {caption}"


def _key(case, law, gains, tau, mode_id, model="causal"):
    return SimSpec(case, law, gains, tau, "none", None, model).with_mode(mode_id)


class _Writer:
    """Saves figures into ``out`` through the reproduction's progress ``step``; keeps their captions."""

    def __init__(self, sims, out, settings, step):
        self.sims, self.out, self.settings, self.step = sims, out, settings, step
        self.dpi = 60 if settings.quick else 110
        self.thr = 1e-3 * next(iter(sims.values())).reference_level
        self.written = []

    def save(self, fig, name, caption):
        self.step(f"figure {name}", lambda: fig.savefig(self.out / name, dpi=self.dpi))
        self.written.append({"file": name, "caption": numbered(name, caption)})

    def trials_fig(self, key, signal, name, caption, title):
        fig = Figure(figsize=(7, 4), layout="constrained")
        plot_trials(self.sims[key], signal=signal, ax=fig.subplots(), title=title)
        self.save(fig, name, caption)

    def rms_fig(self, keys, labels, name, caption, title, threshold=True):
        fig = Figure(figsize=(7, 4), layout="constrained")
        ax = fig.subplots()
        plot_rms([self.sims[k] for k in keys], labels=labels, ax=ax, threshold=self.thr if threshold else None)
        ax.set_title(title, fontsize="medium")
        self.save(fig, name, caption)


_LABELS = ["indirect, paper's gains", "direct, paper's gains", "indirect, corrected LMIs", "direct, corrected LMIs"]


def _both_gains(case, tau, mode):
    return [_key(case, law, g, tau, mode) for g in ("paper", "designed") for law in ("indirect", "direct")]


def _case1(w):
    """Figs. 2-3."""
    fig = Figure(figsize=(11, 4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    k = _key(1, "indirect", "paper", 4, "none")
    # the common part once above both panels: as two panel titles it overlapped and was cut
    fig.suptitle("Case 1 (tau = 4, no uncertainty, no disturbance), indirect law, paper's gains", fontsize="medium")
    plot_trials(w.sims[k], ax=a1, title="outputs")
    plot_trials(w.sims[k], signal="inputs", ax=a2, title="inputs")
    w.save(fig, "fig02_case1_indirect.png",
           "Fig. 2: Case 1 (nominal, no disturbance, tau = 4), indirect law with the paper's gains.")
    w.rms_fig(_both_gains(1, 4, "none"), _LABELS, "fig03_case1_rms.png",
              "Fig. 3: Case 1 RMS against trial, indirect vs direct; dotted: 0.1 % of the reference level.",
              "Case 1 (nominal, tau = 4): RMS against trial")


def _case2(w, mode):
    """Figs. 4-7."""
    t2 = f"Case 2 (tau = 4, 10 sin(t), kappa {mode})"
    w.trials_fig(_key(2, "indirect", "paper", 4, mode), "outputs", "fig04_case2_indirect_outputs.png",
                 f"Fig. 4: Case 2 outputs, indirect law, paper's gains; uncertainty mode '{mode}' (realisation 0).",
                 t2 + ": indirect outputs, paper's gains")
    w.trials_fig(_key(2, "indirect", "paper", 4, mode), "inputs", "fig05_case2_indirect_inputs.png",
                 f"Fig. 5: Case 2 inputs, indirect law, paper's gains; uncertainty mode '{mode}'.",
                 t2 + ": indirect inputs, paper's gains")
    w.trials_fig(_key(2, "direct", "paper", 4, mode), "outputs", "fig06_case2_direct_outputs.png",
                 f"Fig. 6: Case 2 outputs, direct law, paper's gains; uncertainty mode '{mode}'.",
                 t2 + ": direct outputs, paper's gains")
    w.rms_fig(_both_gains(2, 4, mode), _LABELS, "fig07_case2_rms.png",
              f"Fig. 7: Case 2 RMS against trial (mean over {w.settings.realisations} realisations, band min-max),"
              f" uncertainty mode '{mode}'.", t2 + ": RMS")


def _case3(w, mode):
    """Figs. 8-14."""
    for tau, figs in ((4, ("fig08", "fig09", "fig10", "fig13")), (10, ("fig11", "fig12", None, "fig14"))):
        t3 = f"Case 3 (tau = {tau}, 10 sin(t) + w, kappa {mode})"
        key = _key(3, "indirect", "paper", tau, mode)
        w.trials_fig(key, "outputs", f"{figs[0]}_case3_tau{tau}_indirect_outputs.png",
                     f"Case 3 outputs, indirect law, paper's gains, tau = {tau}; mode '{mode}'.",
                     t3 + ": indirect outputs, paper's gains")
        w.trials_fig(key, "inputs", f"{figs[1]}_case3_tau{tau}_indirect_inputs.png",
                     f"Case 3 inputs, indirect law, paper's gains, tau = {tau}; mode '{mode}'.",
                     t3 + ": indirect inputs, paper's gains")
        if figs[2]:
            w.trials_fig(_key(3, "direct", "paper", tau, mode), "outputs",
                         f"{figs[2]}_case3_tau{tau}_direct_outputs.png",
                         f"Case 3 outputs, direct law, paper's gains, tau = {tau}; mode '{mode}'.",
                         t3 + ": direct outputs, paper's gains")
        w.rms_fig(_both_gains(3, tau, mode), _LABELS, f"{figs[3]}_case3_tau{tau}_rms.png",
                  f"Case 3 RMS against trial, tau = {tau} (mean and min-max band), mode '{mode}'; no threshold"
                  " line: the non-repetitive disturbance sets a floor far above 0.1 % of the reference.",
                  t3 + ": RMS", threshold=False)


def _modes_and_delay(w):
    """The uncertainty modes (ERRATA C5) and the delay the LMIs do not see."""
    fig = Figure(figsize=(12, 4), layout="constrained")
    modes = sorted({s.mode_id for s in w.sims if (s.case, s.law, s.gains, s.tau) == (2, "indirect", "paper", 4)})
    for ax, case in zip(fig.subplots(1, 2), (2, 3)):
        plot_rms([w.sims[_key(case, "indirect", "paper", 4, m)] for m in modes], labels=modes, ax=ax,
                 threshold=w.thr)
        ax.set_title(f"Case {case}, indirect, paper's gains, tau = 4: every uncertainty mode", fontsize="medium")
    w.save(fig, "fig15_uncertainty_modes.png",
           "How kappa(t) varies decides whether anything converges (ERRATA C5).")
    fig = Figure(figsize=(12, 4), layout="constrained")
    for ax, law in zip(fig.subplots(1, 2), ("indirect", "direct")):
        ks = [_key(2, law, "designed", 4, m, model) for m in ("repeated", "fixed+0.5")
              for model in ("causal", "delay_free")]
        plot_rms([w.sims[k] for k in ks], labels=["repeated, causal", "repeated, delay-free (11)",
                                                  "kappa = +0.5, causal", "kappa = +0.5, delay-free (11)"],
                 ax=ax, threshold=w.thr)
        ax.set_title(f"Case 2 (tau = 4, 10 sin(t)), {law}, corrected-LMI gains", fontsize="medium")
        # below the axes: inside, the legend of four curves hides one of them
        ax.legend(fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)
    w.save(fig, "fig16_delay_matters.png",
           "The LMIs see no delay (ERRATA B1): with uncertainty the causal delayed loop and the delay-free"
           " model part ways.")


def _radius_map(w, rmap):
    """The radius certified for the loop that runs against tau, and the full-information bound."""
    rows = rmap["rows"]
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    taus = [x["tau"] for x in rows]
    ax.plot(taus, [x["stabilisability_radius"] for x in rows], "k-", label="full-information bound (no controller beats it)")
    aug = [(x["tau"], x["augmented_radius"]) for x in rows if x["augmented_radius"] is not None]
    ax.plot([a for a, _ in aug], [b for _, b in aug], "s-", label="Theorem 1 on the delayed plant (augmented)")
    ax.plot(taus, [x["predictor_radius"] for x in rows], "o-",
            label="observer + predictor, corrected Theorem 1 (paper's structure)")
    ax.axhline(0.5, color="r", ls=":", label="the case study's radius 0.5")
    ax.set(xlabel="input delay tau (samples)", ylabel="certified radius ||Delta||", yscale="log",
           title="Injection molding: inner loop certified for the loop that runs, against tau")
    from matplotlib.ticker import MaxNLocator, NullFormatter

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))       # a delay is a whole number of samples
    ax.yaxis.set_minor_formatter(NullFormatter())                # decades only: minor labels crowded the axis
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    w.save(fig, "fig17_radius_vs_tau.png",
           f"The radius certified for the loop that runs against the delay (tau = {taus[0]}..{taus[-1]};"
           f" the augmented design to tau = {aug[-1][0]}), below the full-information bound.")


def _finals(row: dict) -> tuple[list[int], list[float]]:
    ds = sorted(int(d) for d in row)
    return ds, [row[str(d)]["rms_final"] if row[str(d)]["rms_final"] is not None else np.nan for d in ds]


def _delay_errors(w, table):
    """RMS after the trials against the plant's true delay: the paper's laws, and (full run) the law
    designed over a range of delays."""
    fig = Figure(figsize=(12, 4), layout="constrained")
    ranges = table.get("ranges", {})
    for ax, tau in zip(fig.subplots(1, 2), (4, 10)):
        for case in (1, 2, 3):
            for kind, mark in (("indirect", "o-"), ("direct", "s--")):
                row = table["rows"][f"case{case}/{kind}/paper/tau{tau}"]
                ax.plot(*_finals(row), mark, label=f"Case {case}, {kind}")
        if f"tau{tau}" in ranges:
            rr = ranges[f"tau{tau}"]
            lo, hi = rr["range"]
            ax.axvspan(lo - 0.5, hi + 0.5, color="0.9", zorder=0)
            ax.plot(*_finals(rr["runs"]), "k^-", lw=2, label=f"indirect, designed over {lo}..{hi} (shaded)")
        if f"direct/tau{tau}" in ranges:
            rr = ranges[f"direct/tau{tau}"]
            ax.plot(*_finals(rr["runs"]), "kv--", lw=2, label=f"direct, designed over {rr['range'][0]}..{rr['range'][1]}")
        if f"adaptive/tau{tau}" in ranges:
            rr = ranges[f"adaptive/tau{tau}"]
            ax.plot(*_finals(rr["runs"]), "m*-", lw=2,
                    label=f"adaptive experiment, starts over {rr['range'][0]}..{rr['range'][1]}")
        ax.axvline(tau, color="k", ls=":", lw=1)
        ax.axhline(row[str(tau)]["rms_trial0"], color="r", ls=":", lw=1, label="RMS of trial 0")
        ax.set(yscale="log", xlabel="the plant's true input delay (samples)",
               ylabel=f"RMS after {table['trials']} trials (pressure units)",
               title=f"Paper's gains with a {tau}-step predictor (dotted: tau = {tau})"
               + (f"\nblack: laws designed over {ranges[f'tau{tau}']['range'][0]}..{ranges[f'tau{tau}']['range'][1]}"
                  if f"tau{tau}" in ranges else ""))
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize="small", ncol=2)
    w.save(fig, "fig18_delay_error.png",
           "A delay one sample off destroys every law of the paper: RMS after the trials against the plant's true"
           " delay, on the nominal plant without disturbance"
           + ("; laws designed over a range of delays (design_over_delays, indirect and direct) learn on each of"
              " them, to a floor" if any(not k.startswith("adaptive/") for k in ranges) else
              " (the full run adds laws designed over a range of delays)")
           + ("; the adaptive experiment estimates the delay after its first trial and switches to a law designed"
              " for it." if any(k.startswith("adaptive/") for k in ranges) else "."))


def start_figures(sims: dict, out: Path, settings: Any, step: Callable) -> _Writer:
    """Write the figures of the simulations; :func:`finish_figures` adds the radius map's."""
    w = _Writer(sims, out, settings, step)
    _case1(w)
    _case2(w, FIGURE_MODE)
    _case3(w, FIGURE_MODE)
    _modes_and_delay(w)
    return w


def finish_figures(w: _Writer, radius_map: dict | None, delay_table: dict | None = None) -> list[dict]:
    """The radius map's figure (and the delay errors'), then ``[{"file", "caption"}]`` of every figure written."""
    if radius_map:
        _radius_map(w, radius_map)
    if delay_table:
        _delay_errors(w, delay_table)
    return sorted(w.written, key=lambda f: f["file"])       # the report lists them in number order


def write_figures(sims: dict, out: Path, settings: Any, step: Callable,
                  radius_map: dict | None = None) -> list[dict]:
    """Write every figure into ``out``; returns ``[{"file", "caption"}]``."""
    return finish_figures(start_figures(sims, out, settings, step), radius_map)
