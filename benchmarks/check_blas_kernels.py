"""Every public design and certificate under two BLAS kernels: the same verdicts, values within tolerance.

Runs the list below in a subprocess per kernel, with ``OPENBLAS_CORETYPE=Haswell`` and ``=Nehalem``
(both run on any x86-64 machine with AVX2; the numpy and CVXOPT wheels' OpenBLAS read it), and prints
one table: each value under both kernels, their relative difference and whether the verdicts agree.
Exits 1 if a verdict differs or a value differs by more than its tolerance.

It does nothing where the environment already sets ``OPENBLAS_CORETYPE``: some machines set it
because older OpenBLAS builds compute wrong results on their processor, and that setting is left
alone (as tests and CI leave it). Run by hand: ``python benchmarks/check_blas_kernels.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

KERNELS = ("Haswell", "Nehalem")

# (name, relative tolerance, expression returning a number or a verdict; `ilc` and `proc(tau)` in scope).
# A level's tolerance is the solver's; a radius is certified within 1e-3 below its optimum, so two
# kernels' radii agree to about that.
CHECKS = [
    ("Theorem 1 (delay-free), gamma_c", 1e-6, "ilc.design_inner_loop(proc(4), model='delay_free').gamma"),
    ("Theorem 1 (predictor, causal), gamma", 1e-6, "ilc.design_inner_loop(proc(4)).gamma"),
    ("Theorem 1 (augmented, tau 10, r 0.2), gamma", 1e-6,
     "ilc.design_inner_loop(proc(10), radius=0.2, structure='augmented').gamma"),
    ("Theorem 1 objective='radius', tau 4", 1e-3, "ilc.design_inner_loop(proc(4), objective='radius').radius"),
    ("Theorem 2, K3", 1e-4, "float(ilc.design_indirect_ilc(proc(4), _inner(), disturbance='none').law.K3[0, 0])"),
    ("Theorem 3 (causal), certified", 0, "ilc.certify(proc(4), ilc.design_indirect_ilc(proc(4), _inner(),"
     " disturbance='repetitive')).certified"),
    ("Theorem 3 at radius 0 (delay-free), designed", 0,
     "ilc.design_indirect_ilc(proc(4), _free(), disturbance='repetitive', radius=0, model='delay_free').status"),
    ("Theorem 4 (delay-free), gamma", 1e-6,
     "ilc.design_indirect_ilc(proc(4), _free(), disturbance='nonrepetitive', model='delay_free').gamma"),
    ("(66), Kd2", 1e-4, "float(ilc.design_direct_ilc(proc(4), model='delay_free').law.Kd2[0, 0])"),
    ("(68) causal, certified", 0, "ilc.certify(proc(4), ilc.design_direct_ilc(proc(4), disturbance='repetitive',"
     " radius=0.3)).certified"),
    ("(70) at radius 0.5, gamma_d", 1e-6,
     "ilc.design_direct_ilc(proc(4), disturbance='nonrepetitive', model='delay_free').gamma"),
    ("(70) at radius 1, gamma_d", 1e-6,
     "ilc.design_direct_ilc(proc(4), disturbance='nonrepetitive', radius=1.0, model='delay_free').gamma"),
    ("certify paper Case 3 indirect, tau 10", 0, "ilc.certify(proc(10), ilc.cases.paper_gains(3, 'indirect')).certified"),
    ("certified_radius paper Case 2 indirect, tau 4", 2e-3,
     "ilc.certified_radius(proc(4), ilc.cases.paper_gains(2, 'indirect'))"),
    ("certified_radius paper Case 3 indirect, tau 10", 2e-3,
     "ilc.certified_radius(proc(10), ilc.cases.paper_gains(3, 'indirect'))"),
    ("certified_radius paper Case 3 direct, tau 10", 2e-3,
     "ilc.certified_radius(proc(10), ilc.cases.paper_gains(3, 'direct'))"),
    ("destabilising_radius paper Case 3 indirect, tau 10", 2e-3,
     "ilc.destabilising_radius(proc(10), ilc.cases.paper_gains(3, 'indirect'))"),
    ("stabilisability_radius tau 4", 2e-3, "ilc.stabilisability_radius(proc(4))"),
    ("stabilisability_radius tau 20", 2e-3, "ilc.stabilisability_radius(proc(20))"),
    # a rate is bisected to design.optimal_gains.RATE_TOL (5e-3): two kernels agree to one step of it
    ("codesign_indirect, tau 4, r 0.5, certified rate", 5e-3,
     "ilc.codesign_indirect(proc(4), radius=0.5, inner_radii=[0.5, 0.55]).law.measures['rate']"),
    ("nominal_rate direct, tau 4, r 0.5, the model's certified rate", 5e-3,
     "ilc.design_direct_ilc(proc(4), disturbance='repetitive', objective='nominal_rate').measures['nominal_rate']"),
    # a local method: each kernel follows its own path (line-search steps on certified radii), so the
    # radius after two iterations agrees to a step's worth, not to the solver's tolerance
    ("joint_design direct, tau 4, 2 iterations, certified radius", 2e-2,
     "ilc.joint_design(proc(4), iterations=2).law.radius"),
    # its level is small (gamma 0.039, rho = gamma^2 1.5e-3): CVXOPT's absolute tolerance (1e-7 on the
    # objective rho) guarantees 7e-5 of rho relative, 3e-5 of gamma
    ("consecutive reactor (Ray), Theorem 1 gamma", 1e-4,
     "ilc.design_inner_loop(ilc.cases.consecutive_reactor_case().process).gamma"),
    ("consecutive reactor (Ray), indirect law certified radius", 2e-3,
     "ilc.certified_radius(ilc.cases.consecutive_reactor_case().process, ilc.design_indirect_ilc("
     "ilc.cases.consecutive_reactor_case().process, ilc.design_inner_loop(ilc.cases.consecutive_reactor_case()"
     ".process), disturbance='repetitive', radius=0.1))"),
]

WORKER = r"""
import json, sys, time, warnings
import ilc_control as ilc
warnings.simplefilter("ignore")
_cache = {}
def proc(tau):
    return _cache.setdefault(tau, ilc.cases.injection_molding(tau=tau))
def _inner():
    return _cache.setdefault("inner", ilc.design_inner_loop(proc(4)))
def _free():
    return _cache.setdefault("free", ilc.design_inner_loop(proc(4), model="delay_free"))
out = {}
for name, _, expr in json.loads(sys.argv[1]):
    t = time.perf_counter()
    try:
        value = eval(expr)
        out[name] = {"value": value if isinstance(value, (bool, str)) else float(value)}
    except Exception as exc:
        out[name] = {"error": f"{type(exc).__name__}: {str(exc)[:120]}"}
    out[name]["seconds"] = time.perf_counter() - t
from threadpoolctl import threadpool_info
out["_blas"] = [(i.get("internal_api"), i.get("architecture")) for i in threadpool_info()]
print(json.dumps(out))
"""


def _run(kernel: str) -> dict:
    env = dict(os.environ, OPENBLAS_CORETYPE=kernel)
    res = subprocess.run([sys.executable, "-c", WORKER, json.dumps(CHECKS)], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def _show(x: dict) -> str:
    if "error" in x:
        return "ERROR " + x["error"]
    v = x["value"]
    return str(v) if isinstance(v, (bool, str)) else f"{v:.8g}"


def main() -> int:
    if "OPENBLAS_CORETYPE" in os.environ:
        print(f"OPENBLAS_CORETYPE is set here ({os.environ['OPENBLAS_CORETYPE']}): left as it is, nothing checked")
        return 0
    t0 = time.perf_counter()
    runs = {k: _run(k) for k in KERNELS}
    for k in KERNELS:
        print(f"{k}: OpenBLAS kernels {sorted(set(map(tuple, runs[k].pop('_blas'))))}")
    print(f"| check | {' | '.join(KERNELS)} | relative difference | tolerance | agree |")
    print("|---|" + "---|" * (len(KERNELS) + 3))
    bad = 0
    for name, tol, _ in CHECKS:
        a, b = (runs[k][name] for k in KERNELS)
        if "error" in a or "error" in b:
            diff, ok = "-", ("error" in a) == ("error" in b) and False
        elif isinstance(a["value"], (bool, str)):
            diff, ok = "-", a["value"] == b["value"]
        else:
            d = abs(a["value"] - b["value"]) / max(abs(b["value"]), 1e-300)
            diff, ok = f"{d:.1e}", d <= tol
        bad += not ok
        print(f"| {name} | {_show(a)} | {_show(b)} | {diff} | {tol:g} | {'yes' if ok else 'NO'} |")
    print(f"{len(CHECKS) - bad} of {len(CHECKS)} agree ({time.perf_counter() - t0:.0f} s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
