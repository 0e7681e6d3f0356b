"""A delay known only to a range: what the certificates, the margin and the range design cost.

Run by hand: ``python benchmarks/bench_delay.py [--repeat 3]``. On the paper's plant at tau 4 with
``tau_range=(3, 6)`` and at tau 10 with ``(8, 12)`` it times, best of ``--repeat``:

* ``certify`` of the paper's Case 1 indirect law at its own delay, and over the range (ratio; the
  issue's target: at most 5x for 4 delays);
* ``delay_margin`` over tau - 3 .. tau + 4 (ratio to one certify; target at most 10x);
* ``design_over_delays`` against today's design at one delay (``design_indirect_ilc`` with
  ``objective="rate"`` on Theorem 1's inner loop; target at most 10x);
* as the unit every other benchmark of the project uses, python-control simulating the same inner
  loop over one trial (``ct.forced_response`` of ``law.closed_loop(process)``), measured in the run.

It then runs the range design on the kernel at every constant delay of the range and on a random
delay per trial, and prints the RMS after 30 trials relative to trial 0 (the issue's target: at most
5 %, no trial above trial 0), what other learning rules would do on the same random sequences (a falling
gain; the delays seen, each trial's delay known; each delay seen counted once, also under 1 % output
noise: the lifted recursion), ``Experiment(..., learn_per_delay=True)`` (the last rule as built, its
delays read from each trial) on the same sequences with and without that noise, ``certify_per_delay``
(its cost, the largest radius it certifies, and that learning on 20 plants off the model), what certify over the range costs at radius 0.1 (the lifted small-gain
test along the trial) and the largest radius that test holds at every delay; then the same for the
direct law (the paper's (66) over the range, ``design_direct_ilc`` at one delay, its feasibility LMI and
``objective="rate"`` as the indirect row's, against ``design_over_delays`` of the direct gains, the range law's RMS). ``--adaptive 30`` adds the
adaptive experiment (tau_range 2..8 at tau 4) on plants of every true delay 1..8, from the indirect and
from the direct range law. ``--inner`` times ``design_inner_loop`` on a process with a range alone
(Theorem 1 re-tuned over the range) against the nominal design.
"""

import argparse
import dataclasses
import time
import warnings

import control as ct
import numpy as np

import ilc_control as ilc


def best(fn, repeat):
    times, value = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - t0)
    return value, min(times)


def unit(proc, law, repeat):
    """python-control's one trial of ``law``'s inner loop (``ct.forced_response``), best of ``repeat``: the
    unit every benchmark of the project measures in its own run."""
    cl = law.closed_loop(proc)
    return best(lambda: ct.forced_response(cl, T=np.arange(proc.samples), U=np.ones((cl.ninputs, proc.samples))),
                repeat)[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--adaptive", type=int, default=0, metavar="TRIALS",
                    help="also run the adaptive experiment on every true delay 1..8 for TRIALS trials, indirect and"
                         " direct (about 2 min)")
    ap.add_argument("--inner", action="store_true",
                    help="only the inner loop over the range: design_inner_loop on the range against the nominal design")
    ap.add_argument("--adaptive-only", action="store_true", help="with --adaptive: that experiment alone")
    ap.add_argument("--per-delay-kernel", action="store_true",
                    help="only the kernel's learning per delay, on the range law of Theorem 1's loop")
    args = ap.parse_args()
    warnings.simplefilter("ignore", ilc.InaccurateSolutionWarning)
    if args.per_delay_kernel:
        for tau, rng in ((4, (3, 6)), (10, (8, 12))):
            proc = ilc.cases.injection_molding(tau=tau)
            wide = dataclasses.replace(proc, tau_range=rng, delay_varies="trial")
            law = ilc.cases.paper_gains(1, "indirect").with_tau(tau)
            t_ct = unit(proc, law, args.repeat)
            rd = ilc.design_over_delays(wide, ilc.design_inner_loop(proc, radius=0.0))
            print(f"tau {tau}, range {rng[0]}..{rng[1]}; python-control, one trial of the inner loop: {t_ct * 1e3:.2f} ms")
            _per_delay_kernel(wide, rd.law, t_ct)
        return
    if args.adaptive and args.adaptive_only:
        _adaptive(args.adaptive)
        return
    if args.inner:
        _inner(args.repeat)
        return
    for tau, rng in ((4, (3, 6)), (10, (8, 12))):
        proc = ilc.cases.injection_molding(tau=tau)
        wide = dataclasses.replace(proc, tau_range=rng)
        law = ilc.cases.paper_gains(1, "indirect").with_tau(tau)
        t_ct = unit(proc, law, args.repeat)
        one, t_one = best(lambda: ilc.certify(proc, law, radius=0.0), args.repeat)
        over, t_over = best(lambda: ilc.certify(wide, law, radius=0.0), args.repeat)
        margin, t_margin = best(lambda: ilc.delay_margin(proc, law, radius=0.0), args.repeat)
        inner = ilc.design_inner_loop(proc, radius=0.0)     # the range design is for the nominal plant
        _, t_design = best(lambda: ilc.design_indirect_ilc(proc, inner, objective="rate"), args.repeat)
        rd, t_range = best(lambda: ilc.design_over_delays(wide, inner), args.repeat)
        n = len(wide.delays)
        print(f"tau {tau}, range {rng[0]}..{rng[1]} ({n} delays); python-control, one trial of the inner loop:"
              f" {t_ct * 1e3:.2f} ms")
        print(f"  certify at its delay  {t_one:7.3f} s  ({t_one / t_ct:6.0f}x python-control)  certified {one.certified}")
        print(f"  certify over range    {t_over:7.3f} s  {t_over / t_one:5.2f}x one certify (target <= 5x)"
              f"  certified {over.certified}, witness delay {over.witness_delay}")
        print(f"  delay_margin          {t_margin:7.3f} s  {t_margin / t_one:5.2f}x one certify (target <= 10x)"
              f"  margin {margin.interval}")
        print(f"  design at one delay   {t_design:7.3f} s  (Theorem 1 inner given, objective 'rate')")
        print(f"  design over the range {t_range:7.3f} s  {t_range / t_design:5.2f}x (target <= 10x);"
              f" {rd.searched} candidate(s) certified, filter pole {rd.law.filter_pole}, lead {rd.law.error_lead},"
              f" design delay {rd.law.tau}, certified {rd.certificate.certified}")
        loop = ilc.ILCLoop(wide, rd)
        for d in wide.delays:
            rms = loop.run(31, delay=d, keep="rms").rms
            print(f"    delay {d:>2}: RMS after 30 trials {rms[30]:7.3f} = {100 * rms[30] / rms[0]:5.2f} % of trial 0,"
                  f" max over trials 1..30 {np.max(rms[1:]) / rms[0]:.3f} x trial 0,"
                  f" trials to 1 % of the reference peak: {rd.delays[d]['trials_to_1pct']}")
        _random_trials(loop, rng[0], rng[1])
        _floor(wide, rd)
        _falling_gain(wide, rd)
        _per_delay(wide, rd.law, t_ct)
        _per_delay_kernel(wide, rd.law, t_ct)
        _per_delay_certificate(wide, rd.law, t_one)
        # at a radius: the lifted small-gain test along the trial at every delay of the range
        at, t_at = best(lambda: ilc.certify(wide, rd.law, radius=0.1, search=False), args.repeat)
        print(f"  certify over range at radius 0.1 {t_at:7.3f} s ({t_at / t_over:5.2f}x at radius 0),"
              f" certified {at.certified}; the small-gain test holds to radius {_largest_radius(wide, rd.law):.3f}"
              " at every delay")
        _direct(proc, wide, args.repeat)
    if args.adaptive:
        _adaptive(args.adaptive)


def _random_trials(loop, lo, hi, draws=50):
    """A random delay per trial, uniform over lo..hi: the RMS after 30 trials over ``draws`` sequences (seeds
    0..draws-1), as a distribution, not one draw's number."""
    final, worst = [], []
    for seed in range(draws):
        seq = np.random.default_rng(seed).integers(lo, hi + 1, size=31)
        rms = loop.run(31, delay=seq, keep="rms").rms
        final.append(100 * rms[30] / rms[0])
        worst.append(np.max(rms[1:]) / rms[0])
    final = np.array(final)
    print(f"    a random delay per trial, {draws} sequences: RMS after 30 trials {final.min():.2f} / {np.median(final):.2f}"
          f" / {final.max():.2f} % of trial 0 (min / median / max), at most 5 % in {int(np.sum(final <= 5))} of"
          f" {draws}; max over trials 1..30 {max(worst):.3f} x trial 0")


def _floor(process, rd):
    """What any learnt profile of the range design's loop can do under a delay unknown in each trial
    (``RangeDesign.floor``), relative to trial 0's (the reference's RMS)."""
    T, p = process.samples, process.n_outputs
    r = np.asarray(process.reference, dtype=float).reshape(T, p).reshape(-1)
    ref = float(np.sqrt(np.sum(r[p:] ** 2) / (T - 1)))
    per = [100 * v / ref for v in rd.floor["least_squares"].values()]
    print(f"    any learnt profile of this loop: at least {100 * rd.floor['any_profile_at_least'] / ref:.2f} % of"
          f" trial 0 averaged (RMS) over the delays; the least-squares one leaves {min(per):.2f}..{max(per):.2f} %"
          f" at the delays {process.delays[0]}..{process.delays[-1]}")


def _falling_gain(process, rd, draws=50):
    """What two other learning rules would do on the range law's loop, by the lifted recursion on the same
    sequences as :func:`_random_trials`: a learning gain that falls from trial to trial (the filtered update
    relaxed, ``v <- (1 - g_k) v + g_k Q (v + Lambda e)``), whose profile settles where the mean of the delays'
    maps is inverted; and the best profile for the delays seen so far, each trial's delay known once it ran
    (least squares over the trials run, or over the distinct delays seen, each counted once: the band's
    profile of ``RangeDesign.floor`` once every delay has run). None is built in the toolbox: this measures
    whether they would reach 5 % on every sequence."""
    from ilc_control.analysis.delay import filter_matrix, setpoint_map, update_matrix

    T, p, delays = process.samples, process.n_outputs, process.delays
    r = np.asarray(process.reference, dtype=float).reshape(T, p).reshape(-1)
    G = {d: setpoint_map(process, rd.law, d) for d in delays}
    Lam, Q = update_matrix(rd.law, T, p), filter_matrix(rd.law, T, p)
    I = np.eye(T * p)

    def rms(e):
        return float(np.sqrt(np.sum(e[p:] ** 2) / (T - 1)))

    mean = sum(G.values()) / len(G)
    v_mean = np.linalg.solve(I - Q @ (I - Lam @ mean), Q @ Lam @ r)
    at = ", ".join(f"{100 * rms(r - G[d] @ v_mean) / rms(r):.2f} %" for d in delays)
    print(f"    a falling gain settles at the profile inverting the mean map: {at} at the delays"
          f" {delays[0]}..{delays[-1]}")
    seqs = [np.random.default_rng(seed).integers(delays[0], delays[-1] + 1, size=31) for seed in range(draws)]
    rules = {"the law as built (lifted)": lambda k: 1.0, "gain 1 / (1 + k / 5)": lambda k: 1.0 / (1 + k / 5),
             "gain 1 / (1 + k / 10)": lambda k: 1.0 / (1 + k / 10)}
    for name, gain in rules.items():
        final = []
        for seq in seqs:
            v = np.zeros(T * p)
            for k, d in enumerate(seq[:30]):
                v = (1 - gain(k)) * v + gain(k) * (Q @ (v + Lam @ (r - G[d] @ v)))
            final.append(100 * rms(r - G[seq[30]] @ v) / rms(r))
        _print_draws(f"{name:<26}", np.array(final))
    rows = {d: G[d][p:] for d in delays}
    for name, seen in (("the delays seen, known    ", lambda seq: list(seq[:30])),
                       ("each delay seen once      ", lambda seq: sorted(set(seq[:30].tolist())))):
        final = []
        for seq in seqs:
            # the least-squares profile of the trials run (stacked), the next trial's error at its delay
            A = np.vstack([rows[d] for d in seen(seq)])
            v = np.linalg.lstsq(A, np.tile(r[p:], A.shape[0] // rows[delays[0]].shape[0]), rcond=None)[0]
            final.append(100 * rms(r - G[seq[30]] @ v) / rms(r))
        _print_draws(name, np.array(final))
    # the same with white noise of 1 % of the reference's peak on every measured output: each delay's target
    # e + G_d v (its error as measured, what the profile did removed) averaged over the trials it ran, as
    # Experiment(..., learn_per_delay=True) keeps it
    noise, rs, final = 0.01 * float(np.max(np.abs(r))), np.random.default_rng(0), []
    for seq in seqs:
        target, count, v = {}, {}, np.zeros(T * p)
        for d in seq[:30]:
            e = r - (G[d] @ v + noise * rs.standard_normal(T * p))
            count[d] = count.get(d, 0) + 1
            target[d] = e + G[d] @ v if count[d] == 1 else target[d] + (e + G[d] @ v - target[d]) / count[d]
            seen = sorted(target)
            v = np.linalg.lstsq(np.vstack([rows[x] for x in seen]), np.concatenate([target[x][p:] for x in seen]),
                                rcond=None)[0]
        final.append(100 * rms(r - G[seq[30]] @ v) / rms(r))
    _print_draws("each seen once, 1 % noise ", np.array(final))
    # what carries the noise to the profile: the pseudo-inverse of every delay's map stacked
    print(f"        the stacked maps of delays {delays[0]}..{delays[-1]} have condition number"
          f" {np.linalg.cond(np.vstack(list(rows.values()))):.3g}")


def _per_delay(process, law, t_ct, draws=50):
    """``Experiment(..., learn_per_delay=True)`` on plants whose delay is drawn each trial (the sequences of
    :func:`_random_trials`), without and with white output noise of 1 % of the reference's peak: the RMS
    after 30 trials, how many trials named their delay right, and a trial's cost against the plain
    experiment's and python-control's one trial."""
    lo, hi = process.delays[0], process.delays[-1]
    peak = float(np.max(np.abs(process.reference)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        for noise in (0.0, 0.01 * peak):
            final, right, wrong, cost, timed = [], 0, 0, {True: 0.0, False: 0.0}, 5 * 31    # 5 sequences timed
            for seed in range(draws):
                seq = np.random.default_rng(seed).integers(lo, hi + 1, size=31)
                for learn in (True, False) if seed < 5 else (True,):
                    ex = ilc.Experiment(law, process, ilc.plant_with_trial_delays(process.plant, seq), contains_delay=True,
                                        learn_per_delay=learn, noise=noise, seed=seed)
                    t0 = time.perf_counter()
                    rms = ex.run(31).rms
                    if seed < 5:
                        cost[learn] += time.perf_counter() - t0
                    if learn:
                        final.append(100 * rms[30] / rms[0])
                        named = ex.per_delay.named[1:]
                        right += sum(n == d for n, d in zip(named, seq[1:]))
                        wrong += sum(n is not None and n != d for n, d in zip(named, seq[1:]))
            _print_draws(f"per delay, noise {noise:4.1f}    ", np.array(final))
            print(f"        delays named right in {right} of {30 * draws} trials, wrong in {wrong}; a trial"
                  f" {cost[True] / timed * 1e3:.1f} ms ({cost[True] / cost[False]:.2f}x the plain experiment's,"
                  f" {cost[True] / timed / t_ct:.0f}x python-control's one trial)")


def _per_delay_kernel(process, law, t_ct, draws=50, realisations=1000):
    """``ILCLoop.run(..., learn_per_delay=True)`` on the sequences of :func:`_per_delay` (each trial's delay
    known): the RMS after 30 trials, the time of one sequence against the experiment's (its first five
    sequences, noise-free) and python-control's one trial; then ``realisations`` runs of a ``Delta(t)`` of
    radius 0.02 drawn anew each trial on one sequence, with and without learning per delay."""
    lo, hi = process.delays[0], process.delays[-1]
    loop = ilc.ILCLoop(process, law)
    final, t_kernel, t_ex = [], 0.0, 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        for seed in range(draws):
            seq = np.random.default_rng(seed).integers(lo, hi + 1, size=31)
            t0 = time.perf_counter()
            rms = loop.run(31, delay=seq, learn_per_delay=True, keep="rms").rms
            t_kernel += time.perf_counter() - t0
            final.append(100 * rms[30] / rms[0])
            if seed < 5:
                ex = ilc.Experiment(law, process, ilc.plant_with_trial_delays(process.plant, seq), contains_delay=True,
                                    learn_per_delay=True)
                t0 = time.perf_counter()
                ex.run(31)
                t_ex += time.perf_counter() - t0
    _print_draws("per delay, the kernel     ", np.array(final))
    print(f"        a sequence of 31 trials {t_kernel / draws * 1e3:.1f} ms ({t_ex / 5 / (t_kernel / draws):.1f}x faster"
          f" than the experiment, {t_kernel / draws / t_ct:.0f}x python-control's one trial)")
    small = dataclasses.replace(process, uncertainty=dataclasses.replace(process.uncertainty, radius=0.02))
    seq = np.random.default_rng(0).integers(lo, hi + 1, size=31)
    for learn in (True, False):
        t0 = time.perf_counter()
        rms = ilc.ILCLoop(small, law).run(31, delay=seq, learn_per_delay=learn, keep="rms", uncertainty="fresh",
                                          realisations=realisations, seed=1).rms
        dt = time.perf_counter() - t0
        ratio = 100 * rms[:, 30] / rms[:, 0]
        print(f"        {realisations} realisations, Delta(t) of radius 0.02 drawn each trial,"
              f" {'per delay' if learn else 'the law alone'}: RMS after 30 trials {np.median(ratio):.2f} % median,"
              f" {np.max(ratio):.2f} % worst, at most 5 % in {int(np.sum(ratio <= 5))}; {dt:.2f} s")


def _per_delay_certificate(process, law, t_one, draws=20):
    """``ilc.certify_per_delay``: its cost against one ``certify`` at the law's delay, the largest radius it
    certifies (bisection, 1 %) for a constant delay and one that changes between trials; then, at half the
    latter, ``draws`` plants with a random constant Delta of that norm and a random delay per trial: the
    experiment (its delays named from the trials) against the rule with every delay named right."""
    from ilc_control.analysis.delay import setpoint_map

    for varies in ("constant", "trial"):
        proc = dataclasses.replace(process, delay_varies=varies)
        c, t_c = best(lambda: ilc.certify_per_delay(proc, law, radius=0.02), 1)
        lo, hi = 0.0, 0.5
        while hi - lo > 1e-2 * hi:
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if ilc.certify_per_delay(proc, law, radius=mid).certified else (lo, mid)
        print(f"    certify_per_delay, {varies:8}: {t_c:6.2f} s at radius 0.02 ({t_c / t_one:5.2f}x one certify),"
              f" {len(c.bounds)} seen set(s), bound {c.bound:.3f} at {c.worst}; certified to radius {lo:.4f}")
    r = lo / 2
    T, p = process.samples, process.n_outputs
    ref = np.asarray(process.reference, dtype=float).reshape(-1)
    G0 = {d: setpoint_map(process, law, d) for d in process.delays}
    rng, lo_d, hi_d = np.random.default_rng(11), process.delays[0], process.delays[-1]
    final, oracle, right, wrong, none = [], [], 0, 0, 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ilc.ModelWarning)
        for seed in range(draws):
            D = rng.uniform(-1, 1, size=(2, 2))
            D = r * D / np.linalg.norm(D, 2)
            dA, dB = process.uncertainty.perturbation(D)
            plant = ct.ss(process.A + dA, process.B + dB, process.C, np.zeros((p, process.n_inputs)), process.plant.dt)
            seq = [int(d) for d in np.random.default_rng(seed).integers(lo_d, hi_d + 1, size=31)]
            ex = ilc.Experiment(law, process, ilc.plant_with_trial_delays(plant, seq), contains_delay=True,
                                learn_per_delay=True)
            res = ex.run(31)
            rms = res.rms
            final.append(100 * rms[30] / rms[0])
            named = ex.per_delay.named[1:]
            right += sum(n == d for n, d in zip(named, seq[1:]))
            wrong += sum(n is not None and n != d for n, d in zip(named, seq[1:]))
            none += sum(n is None for n in named)
            # the same rule with every trial's delay named right, from the experiment's trial-1 set-point
            Gd = {d: setpoint_map(process, law, d, D) for d in process.delays}
            v = np.asarray(res.setpoints[1], dtype=float).reshape(-1)
            targets, counts = {}, {}
            for d in seq[1:30]:
                t = ref - Gd[d] @ v + G0[d] @ v
                n = counts.get(d, 0)
                targets[d] = t if n == 0 else targets[d] + (t - targets[d]) / (n + 1)
                counts[d] = n + 1
                seen = sorted(targets)
                v = np.linalg.lstsq(np.vstack([G0[x][p:] for x in seen]), np.concatenate([targets[x][p:] for x in seen]),
                                    rcond=None)[0]
            e = ref - Gd[seq[30]] @ v
            oracle.append(100 * np.sqrt(np.sum(e[p:] ** 2) / (T - 1)) / rms[0])
    print(f"    on {draws} uncertain plants (a constant Delta of norm {r:.4f}, a random delay per trial): delays named"
          f" right in {right} of {30 * draws} trials, wrong in {wrong}, none in {none}")
    _print_draws("per delay, as named ", np.array(final))
    _print_draws("per delay, named right", np.array(oracle))


def _print_draws(name, final):
    print(f"      {name} RMS after 30 trials {final.min():.2f} / {np.median(final):.2f} / {final.max():.2f} %,"
          f" at most 5 % in {int(np.sum(final <= 5))} of {final.size}")


def _direct(proc, wide, repeat):
    """The direct law over the range: the paper's (66) certified over it, today's direct design at one delay
    against ``design_over_delays`` from the paper's direct gains, and the range law on the kernel."""
    paper = ilc.cases.paper_gains(2, "direct").with_tau(proc.tau)
    over = ilc.certify(wide, paper, radius=0.0)
    _, t_design = best(lambda: ilc.design_direct_ilc(proc), repeat)
    # the like-for-like reference: the indirect row's (objective "rate", the fastest certified contraction,
    # as the range design picks the fastest certified law); the feasibility LMI above is the paper's (66)
    _, t_rate = best(lambda: ilc.design_direct_ilc(proc, objective="rate"), repeat)
    rd, t_range = best(lambda: ilc.design_over_delays(wide, ilc.cases.paper_gains(2, "direct")), repeat)
    print(f"  direct law: the paper's (66) over the range certified {over.certified} (at its own delay"
          f" {over.delays[proc.tau].certified}), witness delay {over.witness_delay}")
    print(f"  direct design at one delay {t_design:7.3f} s (design_direct_ilc), {t_rate:7.3f} s (objective='rate');"
          f" over the range {t_range:7.3f} s: {t_range / t_design:5.2f}x the first, {t_range / t_rate:5.2f}x the"
          f" second (target <= 10x); {rd.searched} candidate(s) certified, filter pole"
          f" {rd.law.filter_pole}, lead {rd.law.error_lead}, design delay {rd.law.tau}, certified {rd.certificate.certified}")
    loop = ilc.DirectILCLoop(wide, rd.law)
    lo, hi = wide.delays[0], wide.delays[-1]
    for d in wide.delays:
        rms = loop.run(31, delay=d, keep="rms").rms
        print(f"    delay {d:>2}: RMS after 30 trials {rms[30]:7.3f} = {100 * rms[30] / rms[0]:5.2f} % of trial 0,"
              f" max over trials 1..30 {np.max(rms[1:]) / rms[0]:.3f} x trial 0")
    _random_trials(loop, lo, hi)
    _floor(wide, rd)
    _falling_gain(wide, rd)
    print(f"    the small-gain test along the trial holds to radius {_largest_radius(wide, rd.law):.3f} at every delay")


def _inner(repeat):
    """``design_inner_loop`` on a process with a range (Theorem 1 re-tuned over it, certified by the LMIs at
    every delay) against Theorem 1 at the nominal delay (the issue's target: at most 10x), with the worst
    spectral radius within the trial over the range before and after; python-control's one-trial
    simulation of the nominal inner loop as the unit."""
    for tau, rng, radius, varies in ((4, (3, 6), 0.0, "constant"), (4, (3, 6), 0.1, "trial"),
                                     (4, (3, 6), 0.0, "sample"), (4, (2, 8), 0.0, "constant"),
                                     (10, (8, 12), 0.0, "constant"), (10, (8, 12), 0.1, "trial")):
        proc = ilc.cases.injection_molding(tau=tau)
        wide = dataclasses.replace(proc, tau_range=rng, delay_varies=varies)
        nominal, t_nom = best(lambda: ilc.design_inner_loop(proc, radius=radius), repeat)
        t_ct = unit(proc, nominal.law, repeat)
        try:
            d, t_range = best(lambda: ilc.design_inner_loop(wide, radius=radius), repeat)
        except ilc.InfeasibleDesignError as exc:
            print(f"tau {tau}, {rng[0]}..{rng[1]} {varies}, radius {radius:g}: refused: {exc}")
            continue
        radii = ", ".join(f"{d.measures[f'spectral_radius_delay_{k}']:.4f}" for k in wide.delays)
        print(f"tau {tau}, {rng[0]}..{rng[1]} {varies}, radius {radius:g}: nominal design {t_nom:.3f} s"
              f" ({t_nom / t_ct:.0f}x python-control's {t_ct * 1e3:.2f} ms), over the range {t_range:.3f} s"
              f" = {t_range / t_nom:.2f}x (target <= 10x); worst spectral radius {d.theorem1_spectral_radius:.4f}"
              f" (Theorem 1) -> {d.spectral_radius:.4f}; per delay {radii}")


def _largest_radius(proc, law, tol=1e-2):
    """The largest radius the lifted small-gain test certifies at every delay of the range (bisection)."""
    from ilc_control.analysis import lifted_small_gain

    def holds(r):
        return all(lifted_small_gain(proc, law, d, r).certified for d in proc.delays)

    lo, hi = 0.0, 1.0
    while hi - lo > tol * hi:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return lo


def _adaptive(trials):
    """The adaptive experiment (tau 4, tau_range 2..8, the issue's target) on plants of every delay
    tau - 3 .. tau + 4 (each with its own register): RMS after 30 trials against the reference's; from the
    indirect range law, then from the direct one (which switches to a direct law). The seconds of the first
    plant include what the experiments of one process share (``deploy.adapt`` keeps the starting law's
    certificate and the delay-free design); the later plants reuse them."""
    proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(2, 8))
    r_rms = float(np.sqrt(np.mean(np.asarray(proc.reference)[1:] ** 2)))
    for kind, case in (("indirect", 1), ("direct", 2)):
        start = ilc.design_over_delays(proc, ilc.cases.paper_gains(case, kind))
        print(f"adaptive experiment, {kind} law, tau 4, range 2..8, the starting law designed for delay"
              f" {start.law.tau}; the reference's RMS {r_rms:.2f}")
        for d in range(1, 9):
            t0 = time.perf_counter()
            ex = ilc.Experiment(start.law, proc, ilc.add_input_delay(proc.plant, d), contains_delay=True,
                                adapt_delay=True)
            rms = ex.run(trials + 1).rms
            switched = ("no switch" if ex.switch is None or "delay" not in ex.switch
                        else f"switched to {ex.switch['delay']}")
            print(f"  true delay {d}: RMS after {trials} trials {rms[trials]:.3g} = {100 * rms[trials] / r_rms:.2g} % of"
                  f" the reference's, max over trials 1..{trials} {np.max(rms[1:]) / rms[0]:.3f} x trial 0, {switched},"
                  f" {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
