"""The runtime controller's cost per sample, and an experiment's cost against python-control's.

* ``Runtime.step``: microseconds per sample of the paper's Case 2 laws at tau = 4 (the budget of a
  1 kHz rig is 1000 us, the issue's target 20 us);
* ``Experiment`` on a discrete python-control ``nlsys`` (the injection-molding plant written as one),
  against ``ct.input_output_response`` of the same plant alone for the same samples, in this run;
* the same experiment with ``step_timeout`` (each plant call in a worker thread): the cost per call.

    python benchmarks/bench_runtime.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import control as ct
import numpy as np

import ilc_control as ilc


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    repeat = 3 if args.quick else 7
    proc = ilc.cases.injection_molding(tau=4)
    T = proc.samples
    ys = np.random.default_rng(0).normal(size=(T, 1))
    print("| work | time | ratio |")
    print("|---|---|---|")
    for law in ("indirect", "direct"):
        rt = ilc.Runtime(ilc.cases.paper_gains(2, law), proc)

        def trial():
            rt.begin_trial()
            for t in range(T):
                rt.step(ys[t])
            rt.end_trial()

        trial()
        per = best(trial, repeat) / T
        print(f"| `Runtime.step`, {law} law, tau 4 (a trial of {T} samples, begin/end included) | {per * 1e6:.1f} us"
              f" per sample | {1e-3 / per:.0f} samples in a 1 kHz rig's millisecond |")
    A, B, C = proc.A, proc.B, proc.C
    nl = ct.nlsys(lambda t, x, u, params: A @ x + B @ u, lambda t, x, u, params: C @ x, inputs=1, outputs=1,
                  states=2, dt=1, name="plant")
    trials = 3 if args.quick else 10
    g = ilc.cases.paper_gains(2, "indirect")
    exp_time = best(lambda: ilc.Experiment(g, proc, nl).run(trials), max(1, repeat // 2))
    U = np.sin(np.arange(T * trials))[None]
    io_time = best(lambda: ct.input_output_response(nl, np.arange(T * trials), U), max(1, repeat // 2))
    print(f"| `Experiment` on a discrete `ct.nlsys`, {trials} trials x {T} samples | {exp_time * 1e3:.1f} ms | |")
    print(f"| `ct.input_output_response` of the plant alone, the same {trials * T} samples | {io_time * 1e3:.1f} ms |"
          f" Experiment / python-control = {exp_time / io_time:.2f}x |")
    # a cycle over OPC UA on the simulated machine (loopback): write the profile, run, read the traces
    try:
        from ilc_control.deploy import OpcUaPlant, SimulatedMachine
    except ImportError:         # pragma: no cover - the [machine] extra
        SimulatedMachine = None
    if SimulatedMachine is not None:
        with SimulatedMachine(proc, g) as machine:
            plant = OpcUaPlant(machine.address)
            cycles = best(lambda: ilc.Experiment(g, proc, plant).run(trials), max(1, repeat // 2))
            plant.close()
        print(f"| the same `Experiment` over OPC UA on `SimulatedMachine` (loopback) | {cycles * 1e3:.1f} ms |"
              f" {cycles / trials * 1e3:.1f} ms per cycle; {cycles / io_time:.2f}x python-control's response |")
    # the watchdog's cost: the same experiment with every plant call in a worker thread (step_timeout)
    watched = best(lambda: ilc.Experiment(g, proc, nl, step_timeout=1.0).run(trials), max(1, repeat // 2))
    calls = trials * (T + 1 + proc.tau)
    print(f"| the same `Experiment` with `step_timeout=1.0` | {watched * 1e3:.1f} ms |"
          f" {(watched - exp_time) / calls * 1e6:.0f} us more per plant call |")


if __name__ == "__main__":
    main()
