"""A robustness map serially, on the local process pool and on a dask LocalCluster, and what the full
3600-point map of the sweeps issue would take.

Run by hand: ``python benchmarks/bench_sweep.py [--points 200]`` (needs ``pip install -e ".[distributed]"``).
The map: the case study over tau = 0..6 and 14 radii in [0.05, 1.5], both laws, repetitive disturbance,
50 realisations x 30 trials per point: 196 points (the sizes are printed). The same sweep runs three times: on one
process, on a local pool of 2 workers and on a LocalCluster of 2 single-threaded worker processes; the
three must give the same records (bit for bit; checked). A point's LMIs grow with tau (the augmented
inner-loop design, tried where the predictor design is not certified, has n + tau states and an
observer of as many): a probe times points at tau = 8, 10, 12 too, and the estimate of the full map
(30 delays x 20 radii x 3 laws x 2 disturbances = 3600 points) sums the mean seconds per point over
tau = 0..29, interpolated between measured delays and extrapolated beyond tau = 12 with the growth of
the last three: an extrapolation, by its nature.
"""

import argparse
import time

import numpy as np

import ilc_control as ilc


def grid(points):
    # tau = 0..6 x radii x 2 laws ~ points
    taus = list(range(7))
    return taus, [float(r) for r in np.linspace(0.05, 1.5, max(2, int(round(points / 2 / len(taus)))))]


def same(a, b):
    strip = lambda res: [{k: v for k, v in r.items() if k != "seconds"} for r in res.records]  # noqa: E731
    return strip(a) == strip(b)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=200, help="size of the map (default 200)")
    ap.add_argument("--realisations", type=int, default=50)
    ap.add_argument("--trials", type=int, default=30)
    args = ap.parse_args()
    taus, radii = grid(args.points)
    sweep = ilc.Sweep(ilc.cases.injection_molding, tau=taus, radius=radii, laws=("indirect", "direct"),
                      realisations=args.realisations, trials=args.trials, seed=0)
    print(f"{sweep}: tau {taus}, {len(radii)} radii in [0.05, 1.5]; {args.realisations} realisations x"
          f" {args.trials} trials per point")
    ilc.Sweep(ilc.cases.injection_molding, tau=[0], radius=[0.1], realisations=2, trials=2).run(
        workers=1, progress=False)      # load the kernels once
    t0 = time.perf_counter()
    serial = sweep.run(workers=1, progress=False)
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    pool = sweep.run(workers=2, progress=False)
    t_pool = time.perf_counter() - t0
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        t0 = time.perf_counter()
        dask = sweep.run(client=client, progress=False)
        t_dask = time.perf_counter() - t0
    print(f"serial {t_serial:.1f} s; process pool (2 workers) {t_pool:.1f} s, speed-up {t_serial / t_pool:.2f};"
          f" dask LocalCluster (2 workers) {t_dask:.1f} s, speed-up {t_serial / t_dask:.2f}")
    print(f"same records: pool {same(serial, pool)}, dask {same(serial, dask)}")
    counts = {}
    for r in serial.records:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    print("status:", counts)
    secs = [r["seconds"] for r in serial.records]
    tau_of = [r["tau"] for r in serial.records]
    probe = ilc.Sweep(ilc.cases.injection_molding, tau=[8, 10, 12], radius=[radii[0], radii[len(radii) // 2], radii[-1]],
                      laws=("indirect", "direct"), realisations=args.realisations, trials=args.trials, seed=1)
    t0 = time.perf_counter()
    extra = probe.run(workers=1, progress=False)
    print(f"probe at tau = 8, 10, 12: {len(probe)} points serially in {time.perf_counter() - t0:.0f} s")
    secs += [r["seconds"] for r in extra.records]
    tau_of += [r["tau"] for r in extra.records]
    secs, tau_of = np.array(secs), np.array(tau_of)
    per_tau = {int(t): float(secs[tau_of == t].mean()) for t in sorted(set(tau_of))}
    print("mean seconds per point by tau:", {t: round(v, 2) for t, v in per_tau.items()})
    # between measured delays: log-linear interpolation; beyond the last: the growth of the last three
    # measured delays (the steep start, where the augmented design begins to be tried, is not the trend)
    ts = sorted(per_tau)
    slope, icpt = np.polyfit(ts[-3:], np.log([per_tau[t] for t in ts[-3:]]), 1)

    def estimate(t):
        if t in per_tau:
            return per_tau[t]
        if t < ts[-1]:
            return float(np.exp(np.interp(t, ts, np.log([per_tau[x] for x in ts]))))
        return float(np.exp(icpt + slope * t))

    full = sum(estimate(t) for t in range(30)) * 20 * 3 * 2
    print(f"full 3600-point map ({np.exp(slope):.2f}x per sample of delay beyond tau = {ts[-1]}, an"
          f" extrapolation): {full / 3600:.0f} h on one process, {full / 2 / 3600:.0f} h on this machine's"
          f" 2 cores, {full / 64 / 3600:.1f} h on 64 cores")


if __name__ == "__main__":
    main()
