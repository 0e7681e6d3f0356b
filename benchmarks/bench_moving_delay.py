"""A delay that moves within the trial (``delay_varies="sample"``): what its certificate and its design cost,
and what the law they give learns.

Run by hand: ``python benchmarks/bench_moving_delay.py [--repeat 2] [--draws 20]`` (about 4 min). On the
paper's plant at tau 4 with ``tau_range=(3, 6)`` and at tau 10 with ``(8, 12)``:

* the unit of the project's benchmarks, python-control simulating the Case 1 inner loop over one trial
  (``ct.forced_response``), and one ``certify`` of the paper's Case 1 law at its own delay;
* ``design_over_delays`` for a moving delay from Theorem 1's inner loop (the default), the paper's Case 1
  gains and its direct law (66), best of ``--repeat``, against the design at one delay
  (``design_indirect_ilc(..., objective="rate")`` on Theorem 1's loop; ``design_direct_ilc``);
* ``certify`` of the law found under the moving delay (the switched LMI within the trial, the sector test
  along it, the sequences drawn), its bound, and ``ilc.analysis.moving_delay_test`` alone;
* the kernel on ``--draws`` runs of 31 trials, each trial with its own delay sequence drawn per sample:
  RMS after 30 trials relative to trial 0's (min / median / max), the largest of trials 1..30 relative to
  trial 0's; and the converged RMS at each constant delay of the range (the lifted map's fixed point).
"""

import argparse
import dataclasses
import warnings

import numpy as np

import ilc_control as ilc
from bench_delay import best, unit    # the script's folder is on the path: python benchmarks/bench_moving_delay.py


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--draws", type=int, default=20)
    args = ap.parse_args()
    warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
    for tau, rng in ((4, (3, 6)), (10, (8, 12))):
        proc = ilc.cases.injection_molding(tau=tau)
        moving = dataclasses.replace(proc, tau_range=rng, delay_varies="sample")
        case1 = ilc.cases.paper_gains(1, "indirect").with_tau(tau)
        t_ct = unit(proc, case1, 5)
        _, t_one = best(lambda: ilc.certify(proc, case1, radius=0.0), args.repeat)
        inner = ilc.design_inner_loop(proc, radius=0.0)
        _, t_rate = best(lambda: ilc.design_indirect_ilc(proc, inner, objective="rate"), args.repeat)
        _, t_direct = best(lambda: ilc.design_direct_ilc(proc), args.repeat)
        print(f"tau {tau}, a delay moving within the trial over {rng[0]}..{rng[1]}; python-control, one trial of the"
              f" inner loop {t_ct * 1e3:.2f} ms; one certify at the law's delay {t_one:.2f} s;"
              f" design at one delay: objective='rate' {t_rate:.2f} s, design_direct_ilc {t_direct:.3f} s")
        for name, start, ref in (("Theorem 1's loop", None, t_rate),
                                 ("paper Case 1", ilc.cases.paper_gains(1, "indirect"), t_rate),
                                 ("paper direct (66)", ilc.cases.paper_gains(2, "direct"), t_direct)):
            rd, t_d = best(lambda: ilc.design_over_delays(moving, start), args.repeat)
            law = rd.law
            cert, t_c = best(lambda: ilc.certify(moving, law, radius=0.0), 1)
            test, t_t = best(lambda: ilc.analysis.moving_delay_test(moving, law), 1)
            loop = (ilc.ILCLoop(moving, rd) if isinstance(law, ilc.IndirectLaw)
                    else ilc.DirectILCLoop(moving, law))
            final, peak = [], []
            for seed in range(args.draws):
                D = np.random.default_rng(seed).integers(rng[0], rng[1] + 1, size=(31, proc.samples))
                rms = loop.run(31, delay=D, keep="rms").rms
                final.append(100 * rms[30] / rms[0])
                peak.append(np.max(rms[1:]) / rms[0])
            conv = ", ".join(f"{d}: {row['converged_rms']:.1f}" for d, row in rd.delays.items())
            print(f"  {name:18}: design {t_d:6.2f} s ({t_d / ref:5.1f}x the design at one delay,"
                  f" {t_d / t_ct:7.0f}x python-control), {rd.searched} sector tests; delay {law.tau}, pole"
                  f" {law.filter_pole}, lead {law.error_lead}; certified {cert.certified}")
            print(f"  {'':18}  certify {t_c:5.2f} s ({t_c / t_one:4.1f}x one certify), the test alone {t_t:5.2f} s,"
                  f" ||M||_2 <= {test.bound_text} for every sequence")
            print(f"  {'':18}  {args.draws} runs, a new d(t) every trial: RMS after 30 trials"
                  f" {min(final):.1f} / {np.median(final):.1f} / {max(final):.1f} % of trial 0's, largest of"
                  f" trials 1..30 {max(peak):.3f} x trial 0; converged RMS at each constant delay {conv}"
                  f" (reference level {proc.reference_level:g})")


if __name__ == "__main__":
    main()
