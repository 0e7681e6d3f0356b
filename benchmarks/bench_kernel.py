"""Speed and memory of the trial kernel, against python-control and plain numpy on the same loop.

Run by hand: ``python benchmarks/bench_kernel.py [--quick]``. Every ratio is measured in this
run, on this machine. The loop is the paper's indirect scheme on the causal delayed plant
(Case 2 gains, injection-molding model, 200-sample trials, kappa(t) drawn once per realisation
and repeated on every trial, repetitive disturbance 10 sin(t)):

* python-control runs it as a ``ct.nlsys`` (``ilc_control.laws.closedloop.time_varying_loop``)
  through ``ct.input_output_response``, one call per trial, the PD set-point update in numpy;
* plain numpy runs it sample by sample with every realisation in one vector (the fastest
  way to write this recursion without a compiler);
* the kernel runs every trial of a block of realisations in one compiled call (up to six
  realisations: the serial kernel; more: blocks of up to 256, on every core of the process
  unless ``threads=1``).

FLOP count per realisation and sample (predictor structure, n states, m inputs, p outputs, nd
disturbance channels, nnz the non-zeros of the uncertainty's D Fa and D Fb): output 2pn;
command 2m(p + n); innovation 2pn + p; plant 2n(n + m + nd) + 3 nnz; observer and predictor
2n(n + m + p) each; set-point update 5p^2; RMS 3p. For the paper's model (n = 2, m = p = nd = 1,
nnz = 4): 83 floating-point operations. The machine's limit is taken as cores x clock x 32
(AVX-512: two FMA units of 8 doubles); the kernel runs on one core.
"""

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

import control as ct
import numpy as np

import ilc_control as ilc
from ilc_control.laws.closedloop import time_varying_loop


def best_of(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def python_control_run(proc, gains, kappa, d, trials):
    """All trials of one realisation with python-control; returns outputs (trials, T)."""
    tau, T = proc.tau, proc.samples
    sys_ = time_varying_loop(proc, gains.L, gains.K2 - gains.K1 @ proc.C, kappa)
    s = np.arange(T + tau)
    D = np.concatenate([np.zeros(tau), d])
    yr = np.zeros(T)
    ys = np.zeros((trials, T))
    for k in range(trials):
        if k:
            e = proc.reference - ys[k - 1]
            e_next = np.append(e[1:], e[-1])
            yr = yr + gains.K3[0, 0] * e + gains.K4[0, 0] * (e_next - e)
        W = np.zeros(T + tau)
        W[:T] = gains.K1[0, 0] * yr
        ys[k] = ct.input_output_response(sys_, s, np.vstack([W, D])).outputs[0, tau:]
    return ys


def numpy_run(proc, g, kappa, d, trials):
    """The same loop in numpy, realisations vectorised: kappa (M, T); returns outputs (M, trials, T)."""
    A, B, C, Bd, L = proc.A, proc.B, proc.C, proc.Bd, g.L
    dA, dB = proc.uncertainty.dA_unit, proc.uncertainty.dB_unit
    tau, T = proc.tau, proc.samples
    M, n = kappa.shape[0], A.shape[0]
    Atau, Phi = np.linalg.matrix_power(A, tau), [np.linalg.matrix_power(A, tau - 1 - j) @ B for j in range(tau)]
    G = g.K2 - g.K1 @ C
    r = proc.reference
    yr = np.zeros((M, T))
    out = np.zeros((M, trials, T))
    for k in range(trials):
        if k:
            e = r - out[:, k - 1]
            e_next = np.concatenate([e[:, 1:], e[:, -1:]], axis=1)
            yr = yr + g.K3[0, 0] * e + g.K4[0, 0] * (e_next - e)
        x, xh = np.zeros((n, M)), np.zeros((n, M))
        hist = np.zeros((T + tau, M))          # command issued at s sits at hist[s + tau]
        for t in range(-tau, T):
            if t >= 0:
                out[:, k, t] = (C @ x)[0]
            if t + tau < T:
                xp = Atau @ xh + sum(Phi[j] * hist[t + j] for j in range(tau) if t + j >= 0)
                hist[t + tau] = g.K1[0, 0] * yr[:, t + tau] + (G @ xp)[0]
            if t >= 0:
                v = hist[t]
                innov = (C @ x - C @ xh)
                x = A @ x + kappa[:, t] * (dA @ x) + (B + kappa[:, t] * dB) * v + Bd * d[t]
                xh = A @ xh + B * v + L @ innov
    return out


def flops_per_sample(proc):
    n, m, p, nd = proc.n_states, proc.n_inputs, proc.n_outputs, proc.n_disturbances
    nnz = np.count_nonzero(proc.uncertainty.dA_unit) + np.count_nonzero(proc.uncertainty.dB_unit)
    return (2 * p * n + 2 * m * (p + n) + 2 * p * n + p + 2 * n * (n + m + nd) + 3 * nnz
            + 2 * 2 * n * (n + m + p) + 5 * p * p + 3 * p)


def peak_flops():
    mhz = 0.0
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("cpu MHz"):
                mhz = max(mhz, float(line.split(":")[1]))
    return mhz * 1e6 * 32, os.cpu_count()


CHILD = """
import time
import ilc_control as ilc
t0 = time.perf_counter()
proc = ilc.cases.injection_molding(tau=4)
{body}
# VmHWM, not ru_maxrss: a child's ru_maxrss starts from its parent's peak (kept over fork and exec)
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM")][0].split()[1]
print(time.perf_counter() - t0, int(hwm) / 1024)
"""


def child(body, env=None):
    out = subprocess.run([sys.executable, "-c", CHILD.format(body=body)], capture_output=True, text=True,
                         env=env, check=True)
    seconds, rss = out.stdout.split()[-2:]
    return float(seconds), float(rss)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no 10000-realisation run")
    args = ap.parse_args()
    rep = 2 if args.quick else 5
    trials = 30
    proc = ilc.cases.injection_molding(tau=4)
    g = ilc.cases.paper_gains(2, "indirect")
    loop = ilc.ILCLoop(proc, g)
    run = dict(uncertainty="repeated", disturbance="repetitive", seed=1)
    loop.run(2, **run)
    d = 10 * np.sin(np.arange(proc.samples))

    print("# 1 realisation x 30 trials")
    t_k1, res = best_of(lambda: loop.run(trials, **run), 20)
    dloop = ilc.DirectILCLoop(proc, ilc.cases.paper_gains(2, "direct"))
    dloop.run(2, **run)
    t_d1, _ = best_of(lambda: dloop.run(trials, **run), 20)
    t_r1, _ = best_of(lambda: loop.run(trials, keep="rms", **run), 20)
    print(f"serial kernel, indirect: {t_k1 * 1e3:.2f} ms (keep='rms' {t_r1 * 1e3:.2f} ms); direct: {t_d1 * 1e3:.2f} ms")
    t_ct, ys = best_of(lambda: python_control_run(proc, g, res.kappa[0, 0], d, trials), 1)
    print(f"python-control {t_ct * 1e3:.0f} ms, serial kernel {t_k1 * 1e3:.2f} ms: {t_ct / t_k1:.0f}x"
          f" (max |dy| {np.max(np.abs(ys - res.outputs)):.1e})")
    from ilc_control.sim import engine
    engine.SERIAL_BELOW, below = 0, engine.SERIAL_BELOW
    t_b1, _ = best_of(lambda: loop.run(trials, **run), 20)
    engine.SERIAL_BELOW = below
    print(f"the same run on the block kernel: {t_b1 * 1e3:.2f} ms (serial {t_b1 / t_k1:.1f}x faster)")

    M = 1000
    print(f"\n# {M} realisations x {trials} trials")
    t_rms, resM = best_of(lambda: loop.run(trials, realisations=M, keep="rms", **run), rep)
    t_all, resA = best_of(lambda: loop.run(trials, realisations=M, **run), rep)
    t_fresh, _ = best_of(lambda: loop.run(trials, realisations=M, keep="rms", uncertainty="fresh", seed=1,
                                          disturbance="repetitive"), rep)
    t_nonrep, _ = best_of(lambda: loop.run(trials, realisations=M, keep="rms", uncertainty="fresh", seed=1,
                                           disturbance="nonrepetitive"), rep)
    # another generator (PCG64DXSM): numpy draws every number, block by block on the kernel threads
    t_numpy_draws, _ = best_of(lambda: loop.run(trials, realisations=M, keep="rms", uncertainty="fresh",
                                                seed=np.random.Generator(np.random.PCG64DXSM(1)),
                                                disturbance="nonrepetitive"), rep)
    t_rms1, _ = best_of(lambda: loop.run(trials, realisations=M, keep="rms", threads=1, **run), rep)
    t_fresh1, _ = best_of(lambda: loop.run(trials, realisations=M, keep="rms", uncertainty="fresh", seed=1,
                                           disturbance="repetitive", threads=1), rep)
    t_np, y_np = best_of(lambda: numpy_run(proc, g, resA.kappa[:, 0], d, trials), 1)
    t0 = time.perf_counter()
    for i in range(3):
        python_control_run(proc, g, resA.kappa[i, 0], d, trials)
    t_ctM = (time.perf_counter() - t0) / 3 * M
    flop = flops_per_sample(proc) * M * trials * (proc.samples + proc.tau)
    peak, cores = peak_flops()
    print(f"kernel on {engine.default_threads()} threads: keep='rms' {t_rms * 1e3:.1f} ms, keep='all'"
          f" {t_all * 1e3:.1f} ms, fresh kappa keep='rms' {t_fresh * 1e3:.1f} ms")
    print(f"fresh kappa and non-repetitive disturbance, keep='rms': drawn in the kernel {t_nonrep * 1e3:.1f} ms,"
          f" drawn by numpy (PCG64DXSM) {t_numpy_draws * 1e3:.1f} ms ({t_numpy_draws / t_nonrep:.2f}x)")
    print(f"kernel on 1 thread: keep='rms' {t_rms1 * 1e3:.1f} ms, fresh kappa keep='rms' {t_fresh1 * 1e3:.1f} ms")
    print(f"numpy vectorised over realisations {t_np * 1e3:.0f} ms: kernel {t_np / t_rms:.0f}x faster"
          f" (max |dy| {np.max(np.abs(y_np - resA.outputs)):.1e})")
    print(f"python-control {t_ctM:.0f} s (extrapolated from 3 realisations): kernel {t_ctM / t_rms:.0f}x faster")
    print(f"{flops_per_sample(proc)} flop per realisation-sample: one thread {flop / t_rms1 / 1e9:.2f} GFLOP/s,"
          f" {flop / t_rms1 / peak:.1%} of one core's limit ({peak / 1e9:.0f} GFLOP/s); every thread"
          f" {flop / t_rms / 1e9:.2f} GFLOP/s, {flop / t_rms / peak / cores:.1%} of the machine's ({cores} cores)")

    print("\n# scaling (keep='rms', repeated kappa): ns per realisation-sample")
    print("| M | trials | alpha | tau | ms | ns/sample |\n|---|---|---|---|---|---|")
    for M_, K_, alpha, tau in [(1, 30, 200, 4), (10, 30, 200, 4), (100, 30, 200, 4), (1000, 30, 200, 4),
                               (10000, 30, 200, 4), (1000, 10, 200, 4), (1000, 100, 200, 4),
                               (1000, 30, 50, 4), (1000, 30, 800, 4), (1000, 30, 200, 0),
                               (1000, 30, 200, 10), (1000, 30, 200, 50)]:
        if args.quick and M_ * K_ * alpha > 1000 * 30 * 200:
            continue
        p_ = ilc.cases.injection_molding(tau=tau, alpha=alpha)
        lp = ilc.ILCLoop(p_, g)
        lp.run(1, realisations=M_, keep="rms", **run)
        t, _ = best_of(lambda: lp.run(K_, realisations=M_, keep="rms", **run), rep)
        print(f"| {M_} | {K_} | {alpha} | {tau} | {t * 1e3:.2f} | {t / (M_ * K_ * (alpha + 1 + tau)) * 1e9:.1f} |")

    print("\n# fresh processes")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label, extra in (("one realisation (serial kernels)", ""), ("100 realisations (block kernels)",
                                                                         ", realisations=100")):
            both = (f"ilc.ILCLoop(proc, ilc.cases.paper_gains(2, 'indirect')).run(3{extra})\n"
                    f"ilc.DirectILCLoop(proc, ilc.cases.paper_gains(2, 'direct')).run(3{extra})")
            t_cold, _ = child(both, env)
            t_warm, _ = child(both, env)
            print(f"first call of both laws, {label}, empty numba cache: {t_cold:.1f} s; cache filled:"
                  f" {t_warm:.2f} s")
    if not args.quick:
        for keep in ("rms", "all"):
            body = (f"ilc.ILCLoop(proc, ilc.cases.paper_gains(2, 'indirect')).run(30, realisations=10000,"
                    f" uncertainty='fresh', seed=0, keep='{keep}')")
            try:
                t, rss = child(body)
                print(f"10000 x 30 x 201, fresh kappa, keep='{keep}': {t:.1f} s, peak RSS {rss:.0f} MB")
            except subprocess.CalledProcessError as err:
                print(f"10000 x 30 x 201, keep='{keep}': failed ({err.stderr.strip().splitlines()[-1]})")
    print(f"(this process: peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB)")


if __name__ == "__main__":
    main()
