"""Radii in one SDP against the bisection they replace, measured in the same run.

Run by hand: ``python benchmarks/bench_radii.py [--quick]``. For each radius it prints the value and
seconds of the one-solve path (the package's) and of a bisection of the same certificate (the
package's fallback, ``bisect_radius`` with the same ``holds``), their ratio, and whether the value lies
within the tolerance of the bisection's bracket. Then the costs the issue of one-solve radii set
targets for: ``reproduce --quick`` and the full ``reproduce`` (in a subprocess, 2 workers), and one
sweep point at tau = 12 (design, certificate, full-information bound, 100 x 30 Monte Carlo).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import warnings

import ilc_control as ilc
from ilc_control.analysis import radii
from ilc_control.analysis.causal_lmis import _solve, robust_stability_lmi, trial_lmi
from ilc_control.analysis.robust import _trial
from ilc_control.design.inner_radius import largest_radius
from ilc_control.design.theorem1 import inner_loop_lmi


def timed(fn):
    t0 = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t0


def _law_holds(proc, law, part):
    loop = law.uncertain_loop(proc, "causal", "natural")
    trial = _trial(proc, law, "causal") if part == "all" else None

    def holds(r):
        if _solve(robust_stability_lmi(loop, r), fallback=False) is None:
            return False
        return trial is None or _solve(trial_lmi(*trial, r), fallback=False) is not None

    return holds


def _theorem1_holds(proc):
    def holds(r):
        try:
            inner_loop_lmi(proc, radius=r)[0].solve(fallback=False)
            return True
        except ilc.DesignError:
            return False

    return holds


def row(name, sdp, bisection, tol):
    (r1, t1), (r0, t0) = timed(sdp), timed(bisection)
    inside = r0 * (1 - tol) <= r1 <= r0 / (1 - tol)
    print(f"{name:<52} {r1:9.5f} {t1:7.2f} s | {r0:9.5f} {t0:7.2f} s | {t0 / t1:5.1f}x  {'ok' if inside else 'OUTSIDE'}",
          flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the full reproduce and tau = 20")
    args = ap.parse_args()
    warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
    tol = 1e-3
    print(f"{'radius (tol 1e-3)':<52} {'one SDP':>19} | {'bisection':>19} | ratio")
    p = {tau: ilc.cases.injection_molding(tau=tau) for tau in (4, 10, 20)}
    paper2 = ilc.cases.paper_gains(2, "indirect")
    for tau in (4, 10):
        row(f"certified_radius, paper Case 2 inner loop, tau {tau}",
            lambda: ilc.certified_radius(p[tau], paper2, part="inner", tol=tol),
            lambda: radii.bisect_radius(_law_holds(p[tau], paper2.inner, "inner"), tol), tol)
    for tau in (4, 10):
        for name, law in (("paper Case 3 indirect", ilc.cases.paper_gains(3, "indirect")),
                          ("paper Case 3 direct", ilc.cases.paper_gains(3, "direct"))):
            row(f"certified_radius, {name} (full law), tau {tau}",
                lambda: ilc.certified_radius(p[tau], law, tol=tol),
                lambda: radii.bisect_radius(_law_holds(p[tau], law, "all"), tol), tol)
    for tau in ((4, 10) if args.quick else (4, 10, 20)):
        mats = radii._full_information(p[tau])
        radii._BOUND_CACHE.clear()
        row(f"stabilisability_radius, tau {tau}", lambda: ilc.stabilisability_radius(p[tau], tol=tol),
            lambda: radii.bisect_radius(lambda r: radii._stabilisable(*mats, r), tol), tol)
    for tau in (4, 10):
        aug = p[tau].augmented()
        row(f"Theorem 1's largest radius, augmented, tau {tau} (tol 1e-2)",
            lambda: largest_radius(aug, 1e4, "cvxopt", tol=1e-2),
            lambda: radii.bisect_radius(_theorem1_holds(aug), 1e-2), 1e-2)

    sweep = ilc.Sweep(ilc.cases.injection_molding, tau=[12], radius=[0.2], realisations=100, trials=30, seed=0)
    from ilc_control.sweep.point import evaluate
    rec, t = timed(lambda: evaluate(sweep.factory, sweep.points[0], sweep.settings))
    print(f"sweep point tau 12, radius 0.2 (cold cache of the bound): {t:.1f} s, status {rec['status']},"
          f" certified {rec.get('certified')}")
    for flags in (["--quick"], [] if not args.quick else None):
        if flags is None:
            continue
        with tempfile.TemporaryDirectory() as out:
            _, t = timed(lambda: subprocess.run([sys.executable, "-m", "ilc_control", "reproduce", "--out", out,
                                                 "--no-progress", *flags], check=True, capture_output=True))
        print(f"reproduce {' '.join(flags) or '(full)'}: {t:.1f} s", flush=True)


if __name__ == "__main__":
    main()
