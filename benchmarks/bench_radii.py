"""Radii in one SDP against the bisection they replace, measured in the same run.

Run by hand: ``python benchmarks/bench_radii.py [--quick]``. For each radius it prints the value and
seconds of the one-solve path (the package's) and of the bisection it replaced (``bisect_radius`` over
the LMIs as they were before, full-size and without the KKT retry, copied below), their ratio, and
whether the value lies within the tolerance of the bisection's bracket. Then the costs the issue of one-solve radii set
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
from ilc_control.analysis.causal_lmis import _solve
from ilc_control.analysis.robust import _trial
from ilc_control.design.inner_radius import largest_radius
from ilc_control.design.theorem1 import inner_loop_lmi
from ilc_control.lmi import LMIProgram


def timed(fn):
    t0 = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - t0


def _full_stability(loop, radius):
    """The robust-stability LMI as the bisection solved it before the one-solve radii (size 2N + q)."""
    A, D0, F = loop.A, radius * loop.D0, loop.F
    N, q = A.shape[0], D0.shape[1]
    prog = LMIProgram("robust stability of the causal loop")
    prog.symmetric("P", N)
    prog.scalar("eps")

    def lmi(v, o):
        PA, PD = o.mm(v.P, o.c(A)), o.mm(v.P, o.c(D0))
        return o.sym([[-v.P + v.eps * o.c(F.T @ F), None, PA.T], [-v.eps * o.eye(q), PD.T], [-v.P]],
                     name="robust stability")

    prog.lmi("robust stability", lmi)
    prog.positive("P > 0", lambda v, o: v.P)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound("P <= I", lambda v, o: v.P, 1.0)
    return prog


def _full_trial(Xi0, E, H, n_state, radius):
    """(30) over the ball as the bisection solved it before (size 2N + q)."""
    Nx, q = Xi0.shape[0], E.shape[1]
    E = radius * E
    prog = LMIProgram("stability along the trial of the causal loop (30)")
    prog.symmetric("S1", n_state)
    prog.symmetric("S2", Nx - n_state)

    def S(v, o):
        return o.block([[v.S1, o.zeros(n_state, Nx - n_state)], [o.zeros(Nx - n_state, n_state), v.S2]])

    def lmi(v, o):
        Sv = S(v, o)
        return o.sym([[-Sv + v.eps * o.c(H.T @ H), None, o.mm(Sv, o.c(Xi0)).T],
                      [-v.eps * o.eye(q), o.mm(Sv, o.c(E)).T], [-Sv]], name="(30)")

    prog.scalar("eps")
    prog.lmi("(30) over the ball", lmi)
    prog.positive("S > 0", S)
    prog.positive("eps > 0", lambda v, o: v.eps * o.eye(1))
    prog.bound("S <= I", S, 1.0)
    return prog


def _law_holds(proc, law, part):
    """The bisection's predicate before the one-solve radii: the full-size LMIs, no KKT retry."""
    loop = law.uncertain_loop(proc, "causal", "natural")
    trial = _trial(proc, law, "causal") if part == "all" else None

    def holds(r):
        if _solve(_full_stability(loop, r), fallback=False) is None:
            return False
        return trial is None or _solve(_full_trial(*trial, r), fallback=False) is not None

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
        mats = radii.full_information(p[tau])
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
