"""The law within a cycle on the machine: the exported C's cost per sample, and 30 cycles over OPC UA.

* ``ilc_step`` of the exported C (``-O2``), timed in C over whole cycles (best of many), against
  ``Runtime.step`` (Python) and ``ct.forced_response`` of the same controller as a ``StateSpace``
  (``rt.controller()``), per sample, in this run (the issue's target: <= 1 us per sample);
* 30 cycles of the paper's plant over loopback OPC UA on ``SimulatedMachine`` (the simulation included,
  the server's start apart), against the in-process experiment (target <= 5 s, equal to 1e-10).

    python benchmarks/bench_export.py [--quick]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import control as ct
import numpy as np

import ilc_control as ilc
from bench_runtime import best     # the same timing as the runtime's benchmark (best of n)

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L  /* clock_gettime under -std=c99 */
#include <stdio.h>
#include <time.h>
#include <math.h>
#include "ilc_controller.h"

int main(void) {
    static ilc_state s;
    static double profile[ILC_PROFILE];
    double early[ILC_LEAD * ILC_M + 1], y[ILC_P], u[ILC_M], best = 1e30, sink = 0.0;
    struct timespec a, b;
    int rep, t, i;
    for (i = 0; i < ILC_PROFILE; i++) profile[i] = 200.0;
    ilc_init(&s);
    for (rep = 0; rep < REPS; rep++) {
        ilc_begin_cycle(&s, profile, 1, early);
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (t = 0; t < ILC_T; t++) {
            for (i = 0; i < ILC_P; i++) y[i] = 150.0 + 0.25 * t + 0.01 * rep;
            ilc_step(&s, y, u);
            sink += u[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        double ns = (b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec);
        if (ns < best) best = ns;
    }
    printf("%.3f %g\n", best / ILC_T, sink);
    return 0;
}
"""


def c_step_ns(law, proc, reps: int) -> float | None:
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        return None
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        for name, text in ilc.export_controller(law, proc, "c", u_min=-50.0, u_max=50.0).items():
            (folder / name).write_text(text)
        (folder / "bench.c").write_text(HARNESS)
        subprocess.run([cc, "-std=c99", "-O2", f"-DREPS={reps}", "-o", str(folder / "bench"), str(folder / "bench.c"),
                        str(folder / "ilc_controller.c"), "-lm"], check=True)
        out = subprocess.run([str(folder / "bench")], capture_output=True, text=True, check=True).stdout
    return float(out.split()[0])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    repeat = 3 if args.quick else 7
    proc = ilc.cases.injection_molding(tau=4)
    T = proc.samples
    print("| work | per sample | ratio |")
    print("|---|---|---|")
    for case in (1, 2):
        law = ilc.cases.paper_gains(case, "indirect")
        rt = ilc.Runtime(law, proc, u_min=-50.0, u_max=50.0)
        ys = 150.0 + 0.25 * np.arange(T)

        def trial():
            rt.begin_trial()
            for t in range(T):
                rt.step(ys[t:t + 1])
            rt.end_trial()

        py = best(trial, repeat) / T
        ctrl = rt.controller()
        U = np.vstack([ys, np.full(T, 200.0)])
        pc = best(lambda: ct.forced_response(ctrl, T=np.arange(T), U=U), repeat) / T
        c_ns = c_step_ns(law, proc, 2000 if args.quick else 20000)
        if c_ns is None:
            print(f"| Case {case}: no C compiler here | | |")
            continue
        print(f"| Case {case} indirect, tau 4: exported C `ilc_step` (-O2) | {c_ns:.0f} ns |"
              f" {py * 1e9 / c_ns:.0f}x faster than `Runtime.step` ({py * 1e6:.1f} us),"
              f" {pc * 1e9 / c_ns:.0f}x than `ct.forced_response` of `controller()` ({pc * 1e6:.2f} us) |")
    law = ilc.cases.paper_gains(1, "indirect")
    cycles = 30
    t0 = time.perf_counter()
    machine = ilc.deploy.SimulatedMachine(proc, law, u_min=-50.0, u_max=50.0)
    start = time.perf_counter() - t0
    try:
        plant = ilc.deploy.OpcUaPlant(machine.address)
        t0 = time.perf_counter()
        over = ilc.Experiment(law, proc, plant, u_min=-50.0, u_max=50.0).run(cycles)
        wire = time.perf_counter() - t0
        plant.close()
    finally:
        machine.stop()
    t0 = time.perf_counter()
    here = ilc.Experiment(law, proc, proc.plant, u_min=-50.0, u_max=50.0).run(cycles)
    local = time.perf_counter() - t0
    gap = float(np.max(np.abs(over.rms - here.rms) / here.rms))
    print(f"| {cycles} cycles over loopback OPC UA (SimulatedMachine, simulation included) | {wire:.2f} s"
          f" ({wire / cycles * 1e3:.1f} ms a cycle; the server's start {start:.1f} s apart) |"
          f" {wire / local:.1f}x the in-process experiment ({local:.2f} s); RMS equal to {gap:.1e} |")


if __name__ == "__main__":
    main()
