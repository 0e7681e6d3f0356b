"""The LMI size estimate (``ilc_control.lmi.size``) against the solves it estimates, measured in this run.

Run by hand: ``python benchmarks/bench_size.py [--quick]``. For the full-information bound of the
paper's plant at several delays (one SDP of each program, the margin problem, as posed) it prints the
program's size, the estimate of one solve, the measured solve and their ratio; and, as a yardstick of
this machine's speed, python-control's ``ct.dlyap`` on the delayed plant's state in the same run. The
estimate is meant to give the order (it decides a warning at half a minute and a refusal above the
memory limit), not the second.
"""

import argparse
import time

import control as ct
import numpy as np

import ilc_control as ilc
from ilc_control.analysis.causal_lmis import stabilisability_radius_lmi
from ilc_control.analysis.radii import full_information
from ilc_control.lmi import lmi_size


def best_of(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    taus = (4, 10, 20) if args.quick else (4, 10, 20, 30)
    print(f"{'tau':>4} {'unknowns':>9} {'blocks':>16} {'memory MiB':>11} {'estimate s':>11} {'measured s':>11}"
          f" {'measured/estimate':>18} {'ct.dlyap ms':>12}")
    for tau in taus:
        proc = ilc.cases.injection_molding(tau=tau)
        mats = full_information(proc)
        prog = stabilisability_radius_lmi(*mats)
        size = lmi_size(prog)
        measured = best_of(lambda: prog.optimum(lambda v, o: v.w, sense="min", iterations=60), 1 if tau >= 20 else 3)
        Aa = mats[0]
        lyap = best_of(lambda: ct.dlyap(0.9 * Aa / max(1.0, np.max(np.abs(np.linalg.eigvals(Aa)))), np.eye(len(Aa))), 20)
        print(f"{tau:>4} {size.unknowns:>9} {'+'.join(map(str, size.blocks)):>16} {size.memory / 2 ** 20:>11.3g}"
              f" {size.seconds:>11.3g} {measured:>11.3g} {measured / size.seconds:>18.3g} {lyap * 1e3:>12.3g}")


if __name__ == "__main__":
    main()
