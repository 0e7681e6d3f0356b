"""Reproduce Section 5 of the paper end to end: designs, simulations, figures, report, claims.

``reproduce(out)`` designs the indirect law (Theorem 1 with Theorems 2, 3, 4) and the
direct law ((66), (68), (70)) with the corrected LMIs for Cases 1-3, simulates them and
the paper's published gains on the causal delayed loop (Case 3 for tau = 4 and 10),
under every uncertainty mode of ERRATA C5, judges the claims of Section 5
(:mod:`ilc_control.claims`) and writes ``results.json``, ``report.md`` and the figures.
"""

import json
import platform
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import cases, claims
from ._validation import as_int
from .loop import DirectILCLoop, ILCLoop
from .metrics import trials_to

__all__ = ["reproduce", "Settings", "SCHEMA", "MODES"]

SCHEMA = "ilc-control/reproduce/1"
#: uncertainty modes simulated (ERRATA C5): (mode, kappa)
MODES = (("none", None), ("repeated", None), ("fresh", None), ("fixed", 0.5), ("fixed", -0.5))
#: the mode the figures use for Cases 2 and 3: per-sample random kappa, the same on every trial,
#: the only random mode under which the trial-difference model (25) the LMIs certify is exact.
FIGURE_MODE = "repeated"
DISTURBANCE = {1: None, 2: "repetitive", 3: "nonrepetitive"}


@dataclass(frozen=True)
class Settings:
    trials: int = 30
    seed: int = 0
    realisations: int = 50
    quick: bool = False

    @classmethod
    def make(cls, *, trials=None, seed=0, quick=False, realisations=None):
        trials = as_int("trials", trials if trials is not None else (8 if quick else 30), minimum=2)
        realisations = as_int("realisations", realisations if realisations is not None else (3 if quick else 50),
                              minimum=1)
        return cls(trials=trials, seed=as_int("seed", seed), realisations=realisations, quick=bool(quick))


def mode_id(mode, kappa):
    return mode if kappa is None else f"fixed{kappa:+g}"


def _finite(x):
    """JSON has no inf or nan: write them as null (and say so in the schema)."""
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    return x


def _gains_dict(g):
    names = ("L", "K1", "K2", "K3", "K4") if hasattr(g, "K1") else ("Ld", "Kd1", "Kd2", "Kd3")
    return {n: np.asarray(getattr(g, n)).tolist() for n in names}


def _analysis_dict(rep):
    w = rep.worst
    return {"radius": rep.radius,
            "nominal": {"state_radius": rep.nominal.state_radius, "pass_radius": rep.nominal.pass_radius,
                        "max_rho_G": rep.nominal.max_rho_G, "max_gain_G": rep.nominal.max_gain_G,
                        "hinf_2d": rep.nominal.hinf_2d, "stable": rep.nominal.stable},
            "worst": {"kappa": w.kappa, "state_radius": w.state_radius, "max_rho_G": w.max_rho_G,
                      "stable": w.stable},
            "stable_over_uncertainty_set": rep.stable}


def _certificate_dict(cert):
    return {"holds": cert.holds, "margin": cert.margin, "worst_max_eigenvalue": cert.worst,
            "max_eigenvalues": dict(cert.max_eigenvalues), "bounds_ok": cert.bounds_ok}


def design_all(proc, step):
    """Every design of Section 5 with the corrected LMIs, and the as-printed artifact."""
    from .repetitive import stability_along_trial
    from .synthesis import design_direct_ilc, design_indirect_ilc, design_inner_loop, disturbance_loop
    from .synthesis.common import hinf_norm

    out, objects = {}, {}
    notes = {}

    def recorded(label, fn):
        # solver warnings (an optimum approached, not attained: ERRATA A9) go into the results
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            value = step(label, fn)
        notes[label] = [str(w.message) for w in caught]
        return value

    # ERRATA A1: the first Markov parameter of d -> e_r is -C Bd, a lower bound on gamma_c
    out["markov_d_to_er"] = float(np.linalg.norm(proc.C @ proc.Bd, 2))
    inner_n = recorded("Theorem 1 (nominal)", lambda: design_inner_loop(proc, robust=False))
    inner_r = recorded("Theorem 1 (robust)", lambda: design_inner_loop(proc))
    for name, inner, label in (("inner/nominal", inner_n, "Theorem 1 (nominal)"),
                               ("inner/robust", inner_r, "Theorem 1 (robust)")):
        out[name] = {"lmi": "Theorem 1 (14) corrected" + (", Delta = 0" if not inner.robust else ""),
                     "radius": inner.radius, "gains": {"L": inner.L.tolist(), "K1": inner.K1.tolist(),
                                                       "K2": inner.K2.tolist()},
                     "gamma_c": inner.gamma, "hinf_norm": inner.hinf_norm,
                     "spectral_radius_over_uncertainty": inner.spectral_radius,
                     "frozen_hinf_max": inner.frozen_hinf_max, "recovery_error": inner.recovery_error,
                     "certificate": _certificate_dict(inner.certificate), "checks": dict(inner.checks),
                     "warnings": notes[label]}
    specs = [(1, "indirect", lambda: design_indirect_ilc(proc, inner_n)),
             (1, "direct", lambda: design_direct_ilc(proc)),
             (2, "indirect", lambda: design_indirect_ilc(proc, inner_r, disturbance="repetitive")),
             (2, "direct", lambda: design_direct_ilc(proc, disturbance="repetitive")),
             (3, "indirect", lambda: design_indirect_ilc(proc, inner_r, disturbance="nonrepetitive")),
             (3, "direct", lambda: design_direct_ilc(proc, disturbance="nonrepetitive"))]
    for case, law, fn in specs:
        d = recorded(f"Case {case} {law} design", fn)
        objects[(case, law)] = d
        out[f"case{case}/{law}"] = {
            "lmi": d.theorem if law == "indirect" else d.lmi, "radius": d.radius,
            "inner": None if law == "direct" else ("inner/nominal" if case == 1 else "inner/robust"),
            "gains": _gains_dict(d.gains), "gamma": d.gamma,
            "certificate": _certificate_dict(d.certificate), "checks": dict(d.checks),
            "analysis": _analysis_dict(d.analysis), "warnings": notes[f"Case {case} {law} design"]}
    # ERRATA A1 for teaching: (14) as printed, its rho_c set by the bound on W
    printed = []
    for bound in (10.0, 100.0, 1000.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            d = step(f"(14) as printed, W <= {bound:g} I",
                     lambda bound=bound: design_inner_loop(proc, formulation="as_printed", w_bound=bound))
        printed.append({"w_bound": bound, "gamma_c": d.gamma, "rho_c": d.rho, "hinf_norm": d.hinf_norm})
    out["inner/as_printed"] = printed
    # the paper's own gains, analysed as they are
    paper = {}
    for case in (1, 2, 3):
        for law in ("indirect", "direct"):
            g = cases.paper_gains(case, law)
            rep = step(f"analyse paper's Case {case} {law}", lambda g=g: stability_along_trial(proc, g))
            entry = {"gains": _gains_dict(g), "source": g.source, "analysis": _analysis_dict(rep),
                     "lyapunov_vertices": bool(rep.lyapunov_vertices[0])}
            if law == "indirect":
                entry["inner_hinf_norm"] = hinf_norm(disturbance_loop(proc, g.L, g.K1, g.K2))
            paper[f"case{case}/{law}"] = entry
    pd = step("Theorem 4 on the paper's inner loop",
              lambda: design_indirect_ilc(proc, cases.paper_gains(3, "indirect"), disturbance="nonrepetitive"))
    paper["case3/indirect"]["theorem4_gamma_with_its_inner_loop"] = pd.gamma
    return out, paper, objects, (inner_n, inner_r)


def run_specs(settings):
    """The list of simulations: (id, case, law, gains, tau, mode, kappa, model)."""
    specs = []
    for law in ("indirect", "direct"):
        for gains in ("paper", "designed"):
            specs.append((1, law, gains, 4, "none", None, "causal"))
            for mode, kappa in MODES:
                specs.append((2, law, gains, 4, mode, kappa, "causal"))
                for tau in (4, 10):
                    specs.append((3, law, gains, tau, mode, kappa, "causal"))
        # what the LMI guarantees cover: the delay-free model they certify
        for mode, kappa in (("repeated", None), ("fixed", 0.5)):
            specs.append((2, law, "designed", 4, mode, kappa, "delay_free"))
            specs.append((3, law, "designed", 4, mode, kappa, "delay_free"))
    return specs


def sim_id(case, law, gains, tau, mode, kappa, model):
    return f"case{case}/{law}/{gains}/tau{tau}/{mode_id(mode, kappa)}/{model}"


def simulate_all(objects, settings, step):
    procs = {tau: cases.injection_molding(tau=tau) for tau in (4, 10)}
    ref = procs[4].reference_level
    results, summaries = {}, {}
    for case, law, gains, tau, mode, kappa, model in run_specs(settings):
        g = cases.paper_gains(case, law) if gains == "paper" else objects[(case, law)].gains
        Loop = ILCLoop if law == "indirect" else DirectILCLoop
        random = mode in ("repeated", "fresh") or DISTURBANCE[case] == "nonrepetitive"
        M = settings.realisations if random else 1
        key = sim_id(case, law, gains, tau, mode, kappa, model)
        with np.errstate(over="ignore", invalid="ignore"):
            res = Loop(procs[tau], g).run(trials=settings.trials, uncertainty=mode, kappa=kappa,
                                          disturbance=DISTURBANCE[case], realisations=M,
                                          seed=settings.seed, model=model)
            rms = res.rms
            mean = rms.mean(axis=0)
        results[key] = res
        last = min(5, settings.trials)
        summaries[key] = {
            "case": case, "law": law, "gains": gains, "tau": tau, "uncertainty": mode, "kappa": kappa,
            "disturbance": res.disturbance, "model": model, "realisations": M,
            "rms_mean": mean.tolist(), "rms_min": rms.min(axis=0).tolist(), "rms_max": rms.max(axis=0).tolist(),
            "trials_to": {"1%": trials_to(mean, 0.01 * ref, sustained=True),
                          "0.1%": trials_to(mean, 0.001 * ref, sustained=True)},
            "final_rms_mean": float(mean[-last:].mean()),
            "final_rms_max": float(rms[:, -1].max()),
            "bounded": bool(np.all(np.isfinite(rms)) and rms[:, -1].max() < ref),
        }
    step("simulations", lambda: None)
    return results, summaries


def reproduce(out="ilc-reproduction", *, trials=None, seed=0, quick=False, realisations=None,
              progress=True, figures=True):
    """Run the whole reproduction and write ``results.json``, ``report.md`` and the figures.

    Returns the results dictionary (the content of ``results.json``).
    """
    from tqdm.auto import tqdm

    settings = Settings.make(trials=trials, seed=seed, quick=quick, realisations=realisations)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    proc = cases.injection_molding(tau=4)
    # 18 design steps, the simulations, 15 figures
    bar = tqdm(total=19 + (15 if figures else 0), desc="reproduce", disable=not progress, unit="step")
    timings = {}

    def step(name, fn):
        bar.set_postfix_str(name[:40])
        t = time.perf_counter()
        value = fn()
        timings[name] = time.perf_counter() - t
        bar.update(1)
        return value

    try:
        designs, paper, objects, _ = design_all(proc, step)
        sims, summaries = simulate_all(objects, settings, step)
        results = {
            "schema": SCHEMA,
            "settings": {"trials": settings.trials, "seed": settings.seed, "realisations": settings.realisations,
                         "quick": settings.quick, "reference_level": proc.reference_level,
                         "thresholds": {"1%": 0.01 * proc.reference_level, "0.1%": 0.001 * proc.reference_level},
                         "figure_uncertainty_mode": FIGURE_MODE, "python": platform.python_version()},
            "designs": designs,
            "paper": {"gains": paper, "levels": {f"case{c}": v for c, v in cases.PAPER_LEVELS.items()}},
            "simulations": summaries,
        }
        clean = _finite(results)
        # verdicts from the very numbers written to results.json (non-finite -> null)
        clean["claims"] = claims.evaluate(clean)
        if figures:
            from .figures import write_figures
            clean["figures"] = write_figures(sims, out, settings, step)
        clean["timings_s"] = {k: round(v, 4) for k, v in timings.items()}
        clean["elapsed_s"] = round(time.perf_counter() - t0, 3)
        (out / "results.json").write_text(json.dumps(clean, indent=1, allow_nan=False))
        from .report import write_report
        write_report(clean, out / "report.md")
    finally:
        bar.close()
    return clean
