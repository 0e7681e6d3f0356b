"""Reliability and size of the designs: outcome rates on random plants, design time against the state count.

Run by hand from the repository: ``python benchmarks/bench_plants.py [--plants 100] [--sizes 2,4,6,8,10,12,14]``.

Part 1, rates. Random plants from the property tests' generator (``tests/test_properties.py``:
order 1-6 SISO or 2-6 two-by-two, real poles in (-1.4, 1.4), some unstable, tau 0-12, a rank-one
uncertainty of radius 0.2). Every design ends in one of: designed (and its independent checks
passed), infeasible (:class:`ilc.InfeasibleDesignError`), certificate failed (a solution that failed
its independent re-check, the gain recovery included: :class:`ilc.CertificateError`), refused
(another of the package's errors, or ``ValueError`` / ``TypeError`` for a plant it cannot use),
untyped (anything else: a bug).

Part 2, size. A stable SISO plant of n states (poles uniform in (-0.9, 0.9), ``C B = 1``, the same
rank-one uncertainty), each design timed in a fresh process after its imports, with a time limit
(Theorem 3's time is its own: the inner loop it needs is designed before the clock starts).
"""

import argparse
import json
import os
import subprocess
import sys
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

import ilc_control as ilc

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_properties import random_process  # noqa: E402  (the property tests' generator)

TYPED = (ilc.InfeasibleDesignError, ilc.SolverNotAvailableError, ilc.TooLargeError, ValueError, TypeError)


def outcome(fn):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = fn()
        return "designed" if d.valid else "invalid"
    except ilc.CertificateError:
        return "certificate failed"         # the solver's answer failed the independent re-check
    except ilc.InfeasibleDesignError:
        return "infeasible"
    except TYPED:
        return "refused"
    except Exception as exc:  # noqa: BLE001 (counted, and printed: it is a bug)
        print(f"    untyped: {type(exc).__name__}: {exc}"[:200])
        return "untyped"


def rates(plants):
    chains = {
        "robust inner loop (Theorem 1, radius 0.2, delay-free, tau 0)":
            lambda p: ilc.design_inner_loop(random_at(p, 0), model="delay_free"),
        "causal default inner loop (tau <= 4)":
            lambda p: ilc.design_inner_loop(p) if p.tau <= 4 else None,
        "nominal Theorem 1 + Theorem 2 (delay-free, tau 0)":
            lambda p: ilc.design_indirect_ilc(q := random_at(p, 0, robust=False),
                                              ilc.design_inner_loop(q, robust=False, model="delay_free"),
                                              model="delay_free"),
    }
    for outputs in (1, 2):
        print(f"\n{'SISO' if outputs == 1 else '2 x 2'} plants, {plants} of them")
        for name, chain in chains.items():
            counts: Counter = Counter()
            t0 = time.perf_counter()
            for seed in range(plants):
                p = random_process(seed, outputs=outputs)
                if "tau <= 4" in name and p.tau > 4:
                    continue
                counts[outcome(lambda: chain(p))] += 1
            total = sum(counts.values())
            print(f"  {name}: {total} plants, " + ", ".join(f"{counts[k]} {k}" for k in
                  ("designed", "infeasible", "certificate failed", "refused", "untyped", "invalid")) +
                  f"  ({time.perf_counter() - t0:.0f} s)")


def random_at(p, tau, robust=True):
    import dataclasses
    return dataclasses.replace(p, tau=tau, uncertainty=p.uncertainty if robust else None)


SIZE_CHILD = r"""
import json, sys, time, warnings
import numpy as np
import ilc_control as ilc
n = int(sys.argv[1]); which = sys.argv[2]
rng = np.random.default_rng(0)
den = np.poly(rng.uniform(-0.9, 0.9, n))
num = np.concatenate([[0.0], rng.normal(size=n)]); num[1] = 1.0
unc = ilc.NormBoundedUncertainty(D=0.1 * rng.normal(size=(n, 1)), Fa=0.1 * rng.normal(size=(1, n)), Fb=[[0.1]],
                                 radius=0.2)
p = ilc.BatchProcess(plant=ilc.plant_from_tf(num, den), Bd=rng.normal(size=(n, 1)), tau=0, alpha=60,
                     reference=np.ones(61), uncertainty=unc)
warnings.simplefilter("ignore")
def run():
    if which == "theorem1":
        return ilc.design_inner_loop(p, model="delay_free")
    if which == "theorem3":
        return ilc.design_indirect_ilc(p, inner, disturbance="repetitive", model="delay_free")
    return ilc.design_direct_ilc(p, disturbance=which, model="delay_free")
t0 = time.perf_counter()
try:
    if which == "theorem3":
        inner = ilc.design_inner_loop(p, model="delay_free")
        t0 = time.perf_counter()
    d = run(); out = "designed" if d.valid else "invalid"
except ilc.InfeasibleDesignError as exc:
    out = ("inner loop infeasible: " if which == "theorem3" and "inner" not in globals() else "infeasible: ") + str(exc)[:70]
except Exception as exc:
    out = f"error {type(exc).__name__}: {exc}"[:120]
print(json.dumps({"seconds": time.perf_counter() - t0, "outcome": out}))
"""

DESIGNS = {"theorem1": "robust inner loop, Theorem 1", "theorem3": "PD law, Theorem 3 (35)",
           "repetitive": "direct law, (68)", "nonrepetitive": "direct law, (70)"}


def sizes(ns, limit):
    print(f"\nDesign time against the state count (stable SISO plant, radius 0.2, delay-free; limit {limit} s)")
    print("| n | " + " | ".join(DESIGNS.values()) + " |")
    print("|---|" + "---|" * len(DESIGNS))
    for n in ns:
        cells = []
        for which in DESIGNS:
            try:
                out = subprocess.run([sys.executable, "-c", SIZE_CHILD, str(n), which], capture_output=True,
                                     text=True, timeout=limit, env=dict(os.environ, PYTHONWARNINGS="ignore"))
                lines = out.stdout.strip().splitlines()
                if not lines:
                    cells.append("crashed: " + (out.stderr.strip().splitlines() or ["?"])[-1][:60])
                    continue
                res = json.loads(lines[-1])
                cells.append(f"{res['seconds']:.2f} s" + ("" if res["outcome"] == "designed" else
                                                          f" ({res['outcome'].split(':')[0]})"))
            except subprocess.TimeoutExpired:
                cells.append(f"> {limit} s")
        print(f"| {n} | " + " | ".join(cells) + " |", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=100)
    ap.add_argument("--sizes", default="2,4,6,8,10,12,14")
    ap.add_argument("--limit", type=float, default=300)
    ap.add_argument("--skip-rates", action="store_true")
    args = ap.parse_args()
    if not args.skip_rates:
        rates(args.plants)
    sizes([int(s) for s in args.sizes.split(",")], args.limit)


if __name__ == "__main__":
    main()
