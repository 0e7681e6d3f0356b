"""The claims of Section 5, judged from the numbers of a reproduction.

Each claim is a function of the ``results.json`` dictionary alone, so a verdict can
always be recomputed from the file; nothing here is typed in. A verdict is
``"holds"``, ``"holds only when ..."`` or ``"does not hold"``. Criteria are stated
with every claim. Non-finite numbers (a simulation that overflowed) are ``None`` in the file.
"""

from __future__ import annotations

from .specs import SimSpec

__all__ = ["evaluate", "CLAIMS"]

REL_TOL = 0.01   # a reported level "is reproduced" within 1 %


def _sim(r, case, law, gains, tau, mode_id, model="causal"):
    return r["simulations"][SimSpec(case, law, gains, tau, "none", None, model).with_mode(mode_id).key]


def _modes(r):
    """The uncertainty modes of the reproduction (as run for Case 2, indirect, paper's gains)."""
    specs = [SimSpec.from_key(k) for k in r["simulations"]]
    return [s.mode_id for s in specs if (s.case, s.law, s.gains, s.tau, s.model) == (2, "indirect", "paper", 4, "causal")]


def _fmt(x, digits=4):
    if x is None:       # an overflow in the simulation; whether the law diverges is the analysis' to say
        return "non-finite"
    return f"{x:.{digits}g}"


def _verdict(labels, describe):
    """From a dict label -> bool: "holds", "holds only ..." (``describe(good, bad)``) or "does not hold"."""
    good = [k for k, v in labels.items() if v]
    bad = [k for k, v in labels.items() if not v]
    if not bad:
        return "holds"
    if not good:
        return "does not hold"
    return "holds only " + describe(good, bad)


def _modes_text(good, bad):
    return f"when the uncertainty is {', '.join(good)} (not {', '.join(bad)})"


def case1_trials(r: dict) -> dict:
    t = {(law, g): _sim(r, 1, law, g, 4, "none")["trials_to"]["0.1%"]
         for law in ("indirect", "direct") for g in ("paper", "designed")}
    holds = t[("indirect", "paper")] == 3 and t[("direct", "paper")] == 6
    return {"measured": (f"paper's gains: indirect {t[('indirect', 'paper')]}, direct {t[('direct', 'paper')]};"
                         f" corrected-LMI gains: indirect {t[('indirect', 'designed')]},"
                         f" direct {t[('direct', 'designed')]} trials"),
            "verdict": "holds" if holds else "does not hold"}


def case1_faster(r: dict) -> dict:
    t = {(law, g): _sim(r, 1, law, g, 4, "none")["trials_to"]["0.1%"]
         for law in ("indirect", "direct") for g in ("paper", "designed")}

    def faster(g):
        a, b = t[("indirect", g)], t[("direct", g)]
        return a is not None and (b is None or a < b)

    labels = {"the paper's gains": faster("paper"), "the corrected-LMI gains": faster("designed")}
    return {"measured": "; ".join(f"{g}: indirect {t[('indirect', g)]} vs direct {t[('direct', g)]} trials"
                                  for g in ("paper", "designed")),
            "verdict": _verdict(labels, lambda good, bad: "with " + " and ".join(good))}


def case2_asymptotic(r: dict) -> dict:
    thr = r["settings"]["thresholds"]["0.1%"]
    labels, parts = {}, []
    for mode in _modes(r):
        s = _sim(r, 2, "indirect", "paper", 4, mode)
        fin = s["final_rms_mean"]
        ok = s["bounded"] and fin is not None and fin < thr
        labels[mode] = ok
        parts.append(f"{mode}: final RMS {_fmt(fin)}")
    return {"measured": "paper's indirect gains, tau = 4: " + "; ".join(parts),
            "verdict": _verdict(labels, _modes_text)}


def case2_faster(r: dict) -> dict:
    labels, parts = {}, []
    for mode in ("repeated", "none"):
        for thr in ("1%", "0.1%"):
            a = _sim(r, 2, "indirect", "paper", 4, mode)["trials_to"][thr]
            b = _sim(r, 2, "direct", "paper", 4, mode)["trials_to"][thr]
            labels[f"uncertainty {mode}, threshold {thr}"] = a is not None and (b is None or a < b)
            parts.append(f"{mode}, {thr}: indirect {a} vs direct {b}")
    return {"measured": "trials to the threshold (mean RMS, paper's gains): " + "; ".join(parts),
            "verdict": _verdict(labels, lambda good, bad: "for " + "; ".join(good)
                                + " (direct is as fast or faster for " + "; ".join(bad) + ")")}


def _level(measured, paper):
    ok = measured is not None and abs(measured - paper) <= REL_TOL * abs(paper)
    return "holds" if ok else "does not hold"


def gamma_c(r: dict) -> dict:
    paper = r["paper"]["levels"]["case2"]["gamma_c"]
    d = r["designs"]["inner/robust"]
    printed = ", ".join(f"{_fmt(p['gamma_c'])} with W <= {p['w_bound']:g} I" for p in r["designs"]["inner/as_printed"])
    inner_true = r["paper"]["gains"]["case2/indirect"]["inner_hinf_norm"]
    return {"measured": (f"corrected (14): gamma_c = {_fmt(d['gamma_c'], 6)} (lower bound |C Bd| ="
                         f" {_fmt(r['designs']['markov_d_to_er'])}); (14) as printed: {printed};"
                         f" true H-infinity norm of the paper's own inner loop: {_fmt(inner_true)}"),
            "verdict": _level(d["gamma_c"], paper)}


def gamma_d(r: dict) -> dict:
    paper = r["paper"]["levels"]["case3"]["gamma_d"]
    d = r["designs"]["case3/direct"]
    pa = r["paper"]["gains"]["case3/direct"]["analysis"]
    return {"measured": (f"corrected (70): gamma_d = {_fmt(d['gamma'], 6)}; the paper's Case 3 direct gains are"
                         f" {'' if pa['stable_over_uncertainty_set'] else 'not '}stable along the trial over the"
                         f" uncertainty set (worst max rho(G) = {_fmt(pa['worst']['max_rho_G'])})"),
            "verdict": _level(d["gamma"], paper)}


def gamma_ilc(r: dict) -> dict:
    paper = r["paper"]["levels"]["case3"]["gamma"]
    d = r["designs"]["case3/indirect"]
    alt = r["paper"]["gains"]["case3/indirect"]["theorem4_gamma_with_its_inner_loop"]
    return {"measured": (f"Theorem 4 on the corrected inner loop: gamma = {_fmt(d['gamma'], 6)};"
                         f" on the paper's inner loop (L, K1, K2 of Case 3): gamma = {_fmt(alt, 6)}"),
            "verdict": "holds" if any(_level(g, paper) == "holds" for g in (d["gamma"], alt))
            else "does not hold"}


def case3_taus(r: dict) -> dict:
    labels, parts = {}, []
    for mode in _modes(r):
        works = []
        for tau in (4, 10):
            s = _sim(r, 3, "indirect", "paper", tau, mode)
            first, fin = s["rms_mean"][1], s["final_rms_mean"]
            works.append(bool(s["bounded"] and fin is not None and first is not None and fin < first))
            parts.append(f"tau {tau} {mode}: RMS trial 1 {_fmt(first)} -> final {_fmt(fin)}")
        labels[mode] = all(works)
    return {"measured": "paper's indirect gains: " + "; ".join(parts),
            "verdict": _verdict(labels, lambda good, bad: _modes_text(good, bad) + " for both delays")}


def published_certified(r: dict) -> dict:
    labels = {}
    for case in (1, 2, 3):
        for law in ("indirect", "direct"):
            a = r["paper"]["gains"][f"case{case}/{law}"]["analysis"]
            labels[f"Case {case} {law}"] = bool(a["nominal"]["stable"] if case == 1
                                                else a["stable_over_uncertainty_set"])
    return {"measured": "; ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in labels.items()),
            "verdict": _verdict(labels, lambda good, bad: "for " + ", ".join(good) + " (not " + ", ".join(bad) + ")")}


def case3_tau10_certified(r: dict) -> dict:
    rows = [x for x in r.get("certified", {}).get("rows", []) if x["law"] == "case3/indirect" and x["tau"] == 10]
    if not rows:
        return {"measured": "not computed", "verdict": "does not hold"}
    parts, labels = [], {}
    for x in rows:
        labels[f"{x['gains']} gains"] = bool(x["certified_at_0.5"])
        bad = x["destabilising_radius"]
        parts.append(f"{x['gains']} gains: certified up to {_fmt(x['causal_radius'])} on the loop that runs"
                     f" ({_fmt(x['delay_free_radius'])} on the delay-free model), destabilised from"
                     f" {'-' if bad is None else _fmt(bad)}")
    parts.append(f"no causal controller can be certified beyond {_fmt(rows[0]['stabilisability_radius'])}")
    return {"measured": "; ".join(parts),
            "verdict": _verdict(labels, lambda good, bad: "with the " + " and ".join(good))}


def delay_error(r: dict) -> dict:
    table = r.get("delay_errors")
    if not table:
        return {"measured": "not computed", "verdict": "does not hold"}
    labels, parts = {}, []
    for key, row in table["rows"].items():
        tau = int(key.rsplit("tau", 1)[1])
        for d in (tau - 1, tau + 1):
            labels[f"{key} at delay {d}"] = bool(row[str(d)]["tolerates"])
        if "/paper/" in key:
            worst = [row[str(d)]["rms_final"] for d in (tau - 1, tau + 1)]
            parts.append(f"{key.replace('/paper', '')}: RMS after {table['trials']} trials {_fmt(worst[0], 2)} /"
                         f" {_fmt(row[str(tau)]['rms_final'], 2)} / {_fmt(worst[1], 2)} at delay tau - 1 / tau /"
                         " tau + 1")
    n_ok = sum(labels.values())
    for key, rr in table.get("ranges", {}).items():        # beside the claim: what a law designed for it does
        tau, runs = int(key.rsplit("tau", 1)[1]), rr["runs"]
        what = {"direct": "a direct law designed over", "adaptive": "the adaptive experiment started over"}.get(
            rr.get("kind"), "a law designed over")
        tol = sum(bool(runs[str(d)]["tolerates"]) for d in range(rr["range"][0], rr["range"][1] + 1))
        parts.append(f"beside them, {what} delays {rr['range'][0]}..{rr['range'][1]} at tau = {tau}"
                     f" tolerates {tol} of {rr['range'][1] - rr['range'][0] + 1} of them (RMS after"
                     f" {table['trials']} trials {_fmt(runs[str(tau - 1)]['rms_final'], 2)} /"
                     f" {_fmt(runs[str(tau)]['rms_final'], 2)} / {_fmt(runs[str(tau + 1)]['rms_final'], 2)})")
    return {"measured": (f"{n_ok} of {len(labels)} (law, delay tau +- 1) pairs tolerated; the paper's gains: "
                         + "; ".join(parts)),
            "verdict": _verdict(labels, lambda good, bad: f"for {len(good)} of {len(good) + len(bad)} (law, delay) pairs")}


#: (id, the claim, what the paper reports, criterion, judge)
CLAIMS = [
    ("case1_three_vs_six",
     "Case 1: the indirect law tracks near-perfectly after 3 trials, the direct law after 6",
     "3 and 6 trials",
     "first trial from which the RMS stays below 0.1 % of the reference level (trial 0: zero set-point/input)",
     case1_trials),
    ("case1_indirect_faster", "Case 1: the indirect design converges faster than the direct one",
     "indirect faster", "fewer trials to 0.1 % of the reference level", case1_faster),
    ("case2_asymptotic",
     "Case 2: with time-varying uncertainty and the repetitive disturbance, the output tracks the reference"
     " asymptotically", "error converges to a minimum",
     "mean RMS over the last 5 trials below 0.1 % of the reference level, every realisation bounded",
     case2_asymptotic),
    ("case2_indirect_faster", "Case 2: the new (indirect) design converges faster than the direct design",
     "indirect faster", "fewer trials to 1 % and to 0.1 % of the reference level (mean RMS)", case2_faster),
    ("gamma_c", "Theorem 1 gives gamma_c = 5.2622e-5 (Cases 2 and 3)", "5.2622e-5",
     "the corrected LMI's minimum within 1 %", gamma_c),
    ("gamma_d", "(70) gives gamma_d = 110.7080 (Case 3, direct)", "110.7080",
     "the corrected LMI's minimum within 1 %", gamma_d),
    ("gamma", "Theorem 4 gives gamma = 32.1822 (Case 3, indirect)", "32.1822",
     "Theorem 4's minimum within 1 % (on either inner loop)", gamma_ilc),
    ("case3_taus", "Case 3: the design works for tau = 4 and tau = 10", "works for both",
     "with the non-repetitive disturbance: final mean RMS below that of trial 1 and every realisation bounded"
     " (final RMS below the reference level)", case3_taus),
    ("case3_tau10_certified", "Case 3 works at tau = 10 with ||Delta|| <= 0.5 (the loop that runs)",
     "works for tau = 10", "certified (LMIs re-checked) for the causal loop with the true delay over every"
     " Delta with ||Delta|| <= 0.5, time-varying", case3_tau10_certified),
    ("published_certified", "The published gains satisfy the theorems they were designed with",
     "implied", "stable along the trial: nominally (Case 1), over the uncertainty set kappa in [-0.5, 0.5]"
     " (Cases 2-3)", published_certified),
    ("delay_error", "The laws tolerate a delay that is one sample off the one they were designed for",
     "not addressed", "on the nominal plant without disturbance, a predictor of the design delay, the true delay"
     " tau - 1 or tau + 1: RMS after the trials at most 5 % of trial 0's and no trial above trial 0 (every law,"
     " the paper's and the corrected gains, tau = 4 and 10)", delay_error),
]


def evaluate(results: dict) -> list[dict]:
    """Judge every claim from a results dictionary (the content of ``results.json``)."""
    out = []
    for cid, text, paper, criterion, judge in CLAIMS:
        j = judge(results)
        out.append({"id": cid, "claim": text, "paper": paper, "criterion": criterion,
                    "measured": j["measured"], "verdict": j["verdict"]})
    return out
