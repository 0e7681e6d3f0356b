"""Time of every LMI design in the paper: PICOS model building against solver time.

Run by hand: ``python benchmarks/bench_synthesis.py``. For each of the six designs
(Theorem 1 + Theorems 2-4 for the indirect law, (66)/(68)/(70) for the direct law)
it prints the time spent building the PICOS problems, the wall time of
``Problem.solve`` (PICOS's own conversion plus CVXOPT) and CVXOPT's search time, then
the total. A design's total also includes its independent checks (gain recovery,
H-infinity norms by python-control, stability along the trial over the uncertainty
grid). Targets on this 2-core machine: all six designs in under 2 s, PICOS
building under half the solver time.
"""

import time

import ilc_control as ilc


def row(name, sol, total):
    search = sum(s[4] for s in sol.stages)
    print(f"{name:<34} build {sol.build_time * 1e3:7.1f} ms   solve {sol.solve_time * 1e3:7.1f} ms"
          f"   (CVXOPT search {search * 1e3:6.1f} ms)   design total {total * 1e3:7.1f} ms"
          f"   build/solve = {sol.build_time / sol.solve_time:.2f}")
    return sol.build_time, sol.solve_time


def main():
    proc = ilc.cases.injection_molding()
    ilc.design_inner_loop(proc, robust=False, model="delay_free")   # warm-up: imports and first-call costs
    t_all = time.perf_counter()
    timings = []

    def timed(name, fn):
        t0 = time.perf_counter()
        d = fn()
        timings.append(row(name, d.solution, time.perf_counter() - t0))
        return d

    inner_n = timed("Theorem 1, nominal (Case 1)", lambda: ilc.design_inner_loop(proc, robust=False, model="delay_free"))
    inner_r = timed("Theorem 1, robust (Cases 2-3)", lambda: ilc.design_inner_loop(proc, model="delay_free"))
    timed("Theorem 2 (31)", lambda: ilc.design_indirect_ilc(proc, inner_n, model="delay_free"))
    timed("Theorem 3 (35)", lambda: ilc.design_indirect_ilc(proc, inner_r, disturbance="repetitive", model="delay_free"))
    timed("Theorem 4 (45)", lambda: ilc.design_indirect_ilc(proc, inner_r, disturbance="nonrepetitive", model="delay_free"))
    timed("(66)", lambda: ilc.design_direct_ilc(proc, model="delay_free"))
    timed("(68)", lambda: ilc.design_direct_ilc(proc, disturbance="repetitive", model="delay_free"))
    timed("(70)", lambda: ilc.design_direct_ilc(proc, disturbance="nonrepetitive", model="delay_free"))
    wall = time.perf_counter() - t_all
    build = sum(t[0] for t in timings)
    solve = sum(t[1] for t in timings)
    print(f"\nall six designs (8 LMI programs): build {build:.3f} s, solve {solve:.3f} s, "
          f"build/solve = {build / solve:.2f} (target < 0.5)")
    print(f"all six designs, with their certificates and independent checks: {wall:.3f} s wall (target < 2 s)")


if __name__ == "__main__":
    main()
