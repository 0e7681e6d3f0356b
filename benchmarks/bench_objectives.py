"""Learning-gain objectives: how fast the certified laws learn, and how far they are certified.

For the injection-molding chain (tau 4 at radius 0.5, tau 10 at radius 0.2): the inner loop of
``design_inner_loop`` and, for the direct law, ``Ld, Kd1`` of its joint LMI; the learning gains by
each objective ("feasible", the paper's Theorems 3 / (68); "rate"; "nominal_rate"; "radius"), and for
the indirect law the two rates with the inner loop chosen too (``codesign_indirect``); "radius, joint" is
``joint_design`` started from the "radius" row's law (every gain stepped, the radius certified at each
iterate). Per law: the gains,
the certified rate (``certified_rate``), the certified radius (``certified_radius``) against the
full-information bound, and the simulated mean RMS (60 trials, ``uncertainty="repeated"``, 50
realisations, seed 0, repetitive disturbance), with the trials to 1 % and 0.1 % of the reference
RMS. Times are the designs' wall time.

    python benchmarks/bench_objectives.py [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import numpy as np

import ilc_control as ilc


def with_radius(proc, r):
    return dataclasses.replace(proc, uncertainty=dataclasses.replace(proc.uncertainty, radius=r))


def first_below(rms: np.ndarray, level: float) -> int | None:
    below = np.flatnonzero(rms < level)
    return int(below[0]) if below.size else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="tau 4 only, 20 realisations")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    chains = ((4, 0.5),) if args.quick else ((4, 0.5), (10, 0.2))
    realisations = 20 if args.quick else 50
    print("| tau, radius | law | objective | gains (K3/Kd2, K4/Kd3) | design s | certified rate | trials to 1 % "
          "(bound) | certified radius (/ bound) | RMS trial 0 -> 8 -> 30 -> 59 | trials to 1 % / 0.1 % |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for tau, r in chains:
        proc = with_radius(ilc.cases.injection_molding(tau=tau), r)
        bound = ilc.stabilisability_radius(proc)
        inner = ilc.design_inner_loop(proc)
        ref = proc.reference_level
        for law in ("indirect", "direct"):
            codesigned = ("rate, co-designed", "nominal_rate, co-designed") if law == "indirect" else ()
            widest = None       # the "radius" row's design, where "radius, joint" starts
            for objective in ("feasible", "rate", "nominal_rate", "radius", "radius, joint") + codesigned:
                t0 = time.perf_counter()
                if objective == "radius, joint":
                    d = ilc.joint_design(proc, widest).law
                    gains = (d.law.K3.item(), d.law.K4.item()) if law == "indirect" else (d.law.Kd2.item(),
                                                                                          d.law.Kd3.item())
                    Loop = ilc.ILCLoop if law == "indirect" else ilc.DirectILCLoop
                elif objective.endswith("co-designed"):
                    d = ilc.codesign_indirect(proc, radius=r, objective=objective.split(",")[0]).law
                    gains = (d.law.K3.item(), d.law.K4.item())
                    Loop = ilc.ILCLoop
                elif law == "indirect":
                    d = ilc.design_indirect_ilc(proc, inner, disturbance="repetitive", objective=objective)
                    gains = (d.law.K3.item(), d.law.K4.item())
                    Loop = ilc.ILCLoop
                else:
                    d = ilc.design_direct_ilc(proc, disturbance="repetitive", objective=objective)
                    gains = (d.law.Kd2.item(), d.law.Kd3.item())
                    Loop = ilc.DirectILCLoop
                elapsed = time.perf_counter() - t0
                if objective == "radius":
                    widest = d
                rate = ilc.certified_rate(proc, d, radius=r, tol=1e-3)
                radius = ilc.certified_radius(proc, d, tol=1e-2)
                rms = Loop(proc, d).run(60, uncertainty="repeated", disturbance="repetitive",
                                        realisations=realisations, seed=0, keep="rms").rms.mean(axis=0)
                k1, k01 = first_below(rms, 0.01 * ref), first_below(rms, 0.001 * ref)
                print(f"| {tau}, {r} | {law} | {objective} | {gains[0]:.4g}, {gains[1]:.4g} | {elapsed:.1f} | "
                      f"{rate.rate if rate.rate is None else round(rate.rate, 4)} | {rate.trials_to(0.01)} | "
                      f"{radius:.4f} ({radius / bound:.2f}) | {rms[0]:.4g} -> {rms[8]:.4g} -> {rms[30]:.4g} -> "
                      f"{rms[59]:.4g} | {k1} / {k01} |")
        print(f"\nfull-information bound at tau {tau}: {bound:.4f}\n")


if __name__ == "__main__":
    main()
