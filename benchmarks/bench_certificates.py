"""Certificates for the loop that runs: LMI size and time against the delay, and the radius map.

Run by hand: ``python benchmarks/bench_certificates.py [--taus 0:20:2] [--out DIR]``. For every
tau it prints the full-information bound (``stabilisability_radius``), the certified radius of
the paper's structure (observer + predictor) fed by the corrected delay-free Theorem 1 design
(inner loop, radius 0.5), and of the delay-aware design (Theorem 1 on the delayed plant, the
largest radius at which it is feasible), with the size of each LMI and the seconds each took;
the ratio of each radius to the bound; and the time of ``certify`` and ``certified_radius`` of a
full learning law (Theorem 1 + Theorem 3) at that tau. It writes ``radius_vs_tau.png``.
"""

import argparse
import time
import warnings
from pathlib import Path

import ilc_control as ilc
from ilc_control.analysis.causal_lmis import robust_stability_lmi


def timed(fn):
    t0 = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--taus", default="0:20:2", help="first:last:step (default 0:20:2)")
    ap.add_argument("--out", default=".", help="folder for radius_vs_tau.png")
    ap.add_argument("--tol", type=float, default=1e-2)
    args = ap.parse_args()
    a, b, c = (int(x) for x in args.taus.split(":"))
    taus = list(range(a, b + 1, c))
    warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
    p4 = ilc.cases.injection_molding(tau=4)
    inner = ilc.design_inner_loop(p4, model="delay_free")            # the paper's structure, corrected
    law = ilc.design_indirect_ilc(p4, inner, disturbance="repetitive", model="delay_free")
    rows = []
    print(f"{'tau':>3} {'bound':>7} {'s':>5} | {'predictor':>9} {'ratio':>5} {'s':>5} {'LMI':>4} |"
          f" {'augmented':>9} {'ratio':>5} {'s':>6} | {'certify s':>9} {'radius s':>8}")
    for tau in taus:
        proc = ilc.cases.injection_molding(tau=tau)
        bound, t_b = timed(lambda: ilc.stabilisability_radius(proc, tol=args.tol))
        pred, t_p = timed(lambda: ilc.certified_radius(proc, inner, part="inner", tol=args.tol))
        size = robust_stability_lmi(inner.law.uncertain_loop(proc), 0.1)
        lmi_dim = 2 * inner.law.uncertain_loop(proc).n_states + 2
        try:
            aug, t_a = timed(lambda: ilc.design_inner_loop(proc, objective="radius").radius)
        except ilc.InfeasibleDesignError:
            aug, t_a = 0.0, float("nan")
        _, t_c = timed(lambda: ilc.certify(proc, law, radius=0.2))
        _, t_r = timed(lambda: ilc.certified_radius(proc, law, tol=args.tol))
        rows.append((tau, bound, pred, aug))
        print(f"{tau:>3} {bound:7.4f} {t_b:5.1f} | {pred:9.4f} {pred / bound:5.2f} {t_p:5.1f} {lmi_dim:>4} |"
              f" {aug:9.4f} {aug / bound:5.2f} {t_a:6.1f} | {t_c:9.2f} {t_r:8.1f}   ({size.n_scalars} unknowns)")
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    ax.plot([r[0] for r in rows], [r[1] for r in rows], "k-", label="full-information bound (no controller beats it)")
    ax.plot([r[0] for r in rows], [r[2] for r in rows], "o-", label="observer + predictor, corrected Theorem 1 (paper's structure)")
    ax.plot([r[0] for r in rows], [r[3] for r in rows], "s-", label="Theorem 1 on the delayed plant (delay-aware)")
    ax.set(xlabel="input delay tau (samples)", ylabel="certified radius ||Delta||", yscale="log",
           title="Injection molding: radius certified for the loop that runs")
    ax.axhline(0.5, color="r", ls=":", label="the case study's radius 0.5")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    path = Path(args.out) / "radius_vs_tau.png"
    path.parent.mkdir(parents=True, exist_ok=True)      # a new --out folder, made at the end as at the start
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
