"""``report.md``: the reproduction written for a reader of the paper."""

from __future__ import annotations

from pathlib import Path

__all__ = ["write_report"]


def _f(x, d=4):
    return "non-finite" if x is None else (f"{x:.{d}g}" if isinstance(x, float) else str(x))


def _cell(text: str) -> str:
    """A table cell: a bare ``|`` (as in ``|C Bd|``) would end the cell and cut the row."""
    return str(text).replace("|", "\\|")


def _mat(m):
    rows = [", ".join(f"{v:.4g}" for v in row) for row in m]
    return "[" + "; ".join(rows) + "]"


def _claims(r: dict) -> list[str]:
    s = r["settings"]
    lines = [
        "# Reproduction of Section 5 (injection-molding nozzle pressure)",
        "",
        f"Produced by `python -m ilc_control reproduce` with {s['trials']} trials, seed {s['seed']},"
        f" {s['realisations']} realisations of every random setting{' (quick mode)' if s['quick'] else ''}."
        f" Reference level {s['reference_level']:g}: thresholds 1 % = {s['thresholds']['1%']:g},"
        f" 0.1 % = {s['thresholds']['0.1%']:g}. All LMIs are the corrected ones of ERRATA A; all simulations"
        " run the causal delayed loop of ERRATA B2-B3 unless a row says `delay_free`.",
        "",
        *(["> **Quick mode**: few trials and realisations, for testing; verdicts that need many trials"
            " (convergence) are not the reference ones. Run without `--quick` for those.", ""]
          if s["quick"] else []),
        "## Claims of Section 5",
        "",
        "| claim | paper | measured | verdict |",
        "|---|---|---|---|",
    ]
    lines += [f"| {_cell(c['claim'])} | {_cell(c['paper'])} | {_cell(c['measured'])} | **{_cell(c['verdict'])}** |"
              for c in r["claims"]]
    lines += ["", "Criteria (computed from `results.json`, see `ilc_control/paper/claims.py`):", ""]
    return lines + [f"- `{c['id']}`: {c['criterion']}" for c in r["claims"]]


def _designs(r: dict) -> list[str]:
    lines = ["", "## Designs (corrected LMIs)", "",
             "| design | LMI | radius | gains | level | certificate margin | independent checks |",
             "|---|---|---|---|---|---|---|"]
    for name, d in r["designs"].items():
        if not isinstance(d, dict) or "certificate" not in d:
            continue
        gains = ", ".join(f"{k} = {_mat(v)}" for k, v in d["gains"].items())
        level = (f"gamma_c = {_f(d['gamma_c'], 6)}" if "gamma_c" in d else
                 ("-" if d.get("gamma") is None else f"gamma = {_f(d['gamma'], 6)}"))
        checks = "all pass" if all(d["checks"].values()) else ", ".join(k for k, v in d["checks"].items() if not v)
        lines.append(f"| {name} | {d['lmi']} | {d['radius']:g} | {gains} | {level} |"
                     f" {d['certificate']['margin']:.2e} (worst eigenvalue {d['certificate']['worst_max_eigenvalue']:.2e}) |"
                     f" {checks} |")
    notes = [(name, w) for name, d in r["designs"].items() if isinstance(d, dict) for w in d.get("warnings", [])]
    if notes:
        lines += ["", "Solver notes:", ""] + [f"- {name}: {w}" for name, w in notes]
    lines += ["", "(14) as printed (ERRATA A1): its optimum is set by the bound on W and certifies nothing:", ""]
    for p in r["designs"]["inner/as_printed"]:
        lines.append(f"- W <= {p['w_bound']:g} I: gamma_c = {_f(p['gamma_c'])}, while the loop's true"
                     f" H-infinity norm is {_f(p['hinf_norm'])}")
    return lines


def _paper_gains(r: dict) -> list[str]:
    lines = ["", "## The paper's published gains, analysed as they are", "",
             "| gains | nominal: max rho(G) | stable nominally | worst over kappa in [-0.5, 0.5] | stable over the set |",
             "|---|---|---|---|---|"]
    for name, p in r["paper"]["gains"].items():
        a = p["analysis"]
        lines.append(f"| {name} | {_f(a['nominal']['max_rho_G'])} | {a['nominal']['stable']} |"
                     f" kappa = {a['worst']['kappa']:+g}: max rho(G) = {_f(a['worst']['max_rho_G'])} |"
                     f" {a['stable_over_uncertainty_set']} |")
    conv = [(name, p["trial_convergence"]) for name, p in r["paper"]["gains"].items() if "trial_convergence" in p]
    if conv:
        lines += ["", "Over the finite trial (the lifted trial-to-trial map G_T of one trial, no disturbance change):"
                  " the error converges if rho(G_T) < 1, however long it takes; it shrinks on every trial if"
                  " ||G_T|| < 1; otherwise it can first grow by up to the largest ||G_T^k|| found over the"
                  " trials examined. \"diverges\" is said only when rho(G_T) >= 1.", "",
                  "| gains | kappa | rho(G_T) | \\|G_T\\| | verdict |", "|---|---|---|---|---|"]
        for name, cs in conv:
            for c in cs:
                rho = "< 1" if c["asymptotic"] else ">= 1"
                lines.append(f"| {name} | {c['kappa']:+g} | {rho} | {_f(c['norm'])} | {c['verdict']} |")
    return lines


def _table(title: str, text: str, columns: list[str]) -> list[str]:
    """A report section that is a paragraph and a markdown table: its lines up to the first row."""
    return ["", f"## {title}", "", text, "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def _certified(r: dict) -> list[str]:
    c = r.get("certified")
    if not c:
        return []
    lines = _table("Certified for the loop that runs",
                   "Largest radius ||Delta|| for which each law is certified (LMIs re-checked in numpy, full Delta,"
                   " time-varying): on the paper's delay-free model, and on the causal loop with the true delay;"
                   " the smallest radius at which a destabilising constant Delta was found; and the radius beyond"
                   f" which no causal controller can be certified (full information). Tolerance {c['tolerance']:g}"
                   " relative.",
                   ["law", "gains", "tau", "delay-free model", "loop that runs", "destabilised from",
                    "full-information bound", f"certified at {c['radius']:g}"])
    for x in c["rows"]:
        bad = "-" if x["destabilising_radius"] is None else _f(x["destabilising_radius"])
        lines.append(f"| {x['law']} | {x['gains']} | {x['tau']} | {_f(x['delay_free_radius'])} |"
                     f" {_f(x['causal_radius'])} | {bad} | {_f(x['stabilisability_radius'])} |"
                     f" {x['certified_at_0.5']} |")
    return lines


def _radius_map(r: dict) -> list[str]:
    m = r.get("radius_map")
    if not m:
        return []
    lines = _table("The radius certified against the delay",
                   "Inner loop certified for the loop that runs, and its ratio to the full-information bound: the"
                   " paper's structure (observer + predictor) fed by the corrected Theorem 1 design, and the largest"
                   f" radius at which Theorem 1 on the delayed plant is feasible. Tolerance {m['tolerance']:g}"
                   " relative.",
                   ["tau", "full-information bound", "observer + predictor", "ratio", "augmented", "ratio"])
    for x in m["rows"]:
        b, p, a = x["stabilisability_radius"], x["predictor_radius"], x["augmented_radius"]
        aug = "- | -" if a is None else f"{_f(a)} | {a / b:.2f}"
        lines.append(f"| {x['tau']} | {_f(b)} | {_f(p)} | {p / b:.2f} | {aug} |")
    return lines


def _rms(r: dict) -> list[str]:
    lines = ["", "## RMS per trial (mean over realisations)", "",
             "Uncertainty modes (ERRATA C5): `none`; `fixed+-0.5` (constant kappa); `repeated` (random kappa(t),"
             " the same on every trial); `fresh` (drawn anew every trial).", ""]
    K = r["settings"]["trials"]
    show = sorted({0, 1, 2, 3, 5, min(10, K - 1), K - 1})
    lines.append("| simulation | " + " | ".join(f"k={k}" for k in show) + " | to 1 % | to 0.1 % |")
    lines.append("|---|" + "---|" * (len(show) + 2))
    for key, sim in r["simulations"].items():
        vals = " | ".join(_f(sim["rms_mean"][k]) for k in show)
        reach = [f"not within {K}" if sim["trials_to"][t] is None else _f(sim["trials_to"][t]) for t in ("1%", "0.1%")]
        lines.append(f"| {key} | {vals} | {reach[0]} | {reach[1]} |")
    return lines


def _figures(r: dict) -> list[str]:
    lines = ["", "## Figures", ""] if r.get("figures") else []
    for f in r.get("figures", []):
        # the caption once, under the picture (as alt text it was shown a second time by some viewers)
        lines += [f"![{f['file']}]({f['file']})", "", f"*{f['caption']}*", ""]
    return lines


def write_report(r: dict, path: Path) -> None:
    """Write ``report.md`` from a results dictionary (the content of ``results.json``)."""
    lines = _claims(r) + _designs(r) + _paper_gains(r) + _certified(r) + _radius_map(r) + _rms(r) + _figures(r)
    path.write_text("\n".join(lines) + "\n")
