"""Speed of the trial kernel against python-control on the same time-varying ILC loop.

Run by hand: ``python benchmarks/bench_kernel.py``. Both sides simulate the paper's
indirect scheme (Case 2 gains, tau = 4, 200-sample trials, kappa(t) repeated on every
trial, repetitive disturbance). python-control runs the loop as a ``ct.nlsys``
(``ilc_control.laws.closedloop.time_varying_loop``) through ``ct.input_output_response``,
one call per trial with the PD set-point update in numpy between trials; the kernel
runs every trial (and every realisation) in one compiled call.
"""

import time

import control as ct
import numpy as np

import ilc_control as ilc
from ilc_control.laws.closedloop import time_varying_loop

TRIALS = 30


def python_control_run(proc, gains, kappa, d):
    """All trials of one realisation with python-control; returns outputs (trials, T)."""
    tau, T = proc.tau, proc.samples
    sys = time_varying_loop(proc, gains.L, gains.K2 - gains.K1 @ proc.C, kappa)
    s = np.arange(T + tau)
    D = np.concatenate([np.zeros(tau), d])
    yr = np.zeros(T)
    ys = np.zeros((TRIALS, T))
    for k in range(TRIALS):
        if k:
            e = proc.reference - ys[k - 1]
            e_next = np.append(e[1:], e[-1])
            yr = yr + gains.K3[0, 0] * e + gains.K4[0, 0] * (e_next - e)
        W = np.zeros(T + tau)
        W[:T] = gains.K1[0, 0] * yr
        ys[k] = ct.input_output_response(sys, s, np.vstack([W, D])).outputs[0, tau:]
    return ys


def best_of(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    proc = ilc.cases.injection_molding(tau=4)
    gains = ilc.cases.paper_gains(2, "indirect")
    loop = ilc.ILCLoop(proc, gains)
    d = 10 * np.sin(np.arange(proc.samples))
    run = dict(trials=TRIALS, uncertainty="repeated", disturbance="repetitive", seed=1)
    t0 = time.perf_counter()
    loop.run(**run)
    print(f"first kernel call (includes loading or compiling the numba cache): {time.perf_counter() - t0:.2f} s")

    # 1 realisation x 30 trials
    t_k1, res = best_of(lambda: loop.run(**run), 20)
    t_ct1, ys = best_of(lambda: python_control_run(proc, gains, res.kappa[0, 0], d), 2)
    err = np.max(np.abs(ys - res.outputs))
    print(f"1 realisation x {TRIALS} trials: python-control {t_ct1 * 1e3:.1f} ms, "
          f"kernel {t_k1 * 1e3:.3f} ms, speed-up {t_ct1 / t_k1:.0f}x (max |dy| = {err:.1e})")

    # 1000 realisations x 30 trials: python-control extrapolated from 3 realisations
    M, M_ct = 1000, 3
    t_kM, resM = best_of(lambda: loop.run(**run, realisations=M), 3)
    t0 = time.perf_counter()
    for i in range(M_ct):
        python_control_run(proc, gains, resM.kappa[i, 0], d)
    t_ctM = (time.perf_counter() - t0) / M_ct * M
    print(f"{M} realisations x {TRIALS} trials: kernel {t_kM:.3f} s (target < 0.5 s); "
          f"python-control {t_ctM:.0f} s EXTRAPOLATED from {M_ct} realisations; "
          f"speed-up {t_ctM / t_kM:.0f}x")


if __name__ == "__main__":
    main()
