"""Command line: ``python -m ilc_control reproduce`` (the whole of Section 5), ``simulate`` (one case),
``sweep`` (a robustness map over delays and radii), ``certify`` (a saved law on a process file, or the
paper's gains; the certificate and the delay margin) and ``compile`` (the simulation kernels, once)."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from ._cli import _count, _figure, _positive, _saved_law, _trials, _writable, add_machine_commands


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value




def _simulate(args):
    from . import DirectILCLoop, ILCLoop, IndirectLaw, cases
    from .exceptions import DivergenceWarning

    from .model.files import load_process

    proc = load_process(args.process) if args.process else cases.injection_molding(tau=args.tau)
    own = _saved_law(args.law_file) if args.law_file else None
    if args.disturbance is None:
        disturbance = {1: None, 2: "repetitive", 3: "nonrepetitive"}[args.case]
    else:
        disturbance = None if args.disturbance == "none" else args.disturbance
    if args.kappa is not None and args.uncertainty != "fixed":
        raise ValueError(f"--kappa is used only with --uncertainty fixed, got --uncertainty {args.uncertainty}")
    random = args.uncertainty in ("repeated", "fresh") or disturbance == "nonrepetitive"
    if args.realisations != 1 and not random:
        raise ValueError(f"--realisations {args.realisations}: nothing is random with --uncertainty"
                         f" {args.uncertainty} and disturbance {disturbance or 'none'} (use --uncertainty"
                         " repeated or fresh, or a non-repetitive disturbance: case 3)")
    out = _writable(args.out)
    common = dict(trials=args.trials, uncertainty=args.uncertainty, seed=args.seed,
                  disturbance=disturbance, realisations=args.realisations if random else None)
    if args.uncertainty == "fixed":
        common["kappa"] = 0.5 if args.kappa is None else args.kappa
    if own is not None:
        chosen = [("indirect" if isinstance(own, IndirectLaw) else "direct", own)]
    else:
        kinds = ("indirect", "direct") if args.law == "both" else (args.law,)
        chosen = [(kind, cases.paper_gains(args.case, kind)) for kind in kinds]
    laws = tuple(kind for kind, _ in chosen)
    results = []
    with warnings.catch_warnings(record=True) as caught:
        # a divergence is said once below, in words, not as a warning with the installed file's path
        warnings.simplefilter("always", DivergenceWarning)
        for kind, gains in chosen:
            Loop = ILCLoop if kind == "indirect" else DirectILCLoop
            results.append(Loop(proc, gains).run(**common))
    for w in caught:
        if not issubclass(w.category, DivergenceWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    thr = 1e-3 * proc.reference_level
    many = results[0].multiple
    what = f"{args.law_file} on {proc.name or 'the process'}" if own else f"Case {args.case} with the paper's gains"
    print(f"{what}, tau={proc.tau}, uncertainty={results[0].uncertainty},"
          f" disturbance={results[0].disturbance}" + (f", mean of {args.realisations} realisations" if many else ""))
    print(f"{'trial':>5}" + "".join(f" {'RMS ' + r.law:>14}" for r in results))
    rms = [np.atleast_2d(r.rms).mean(axis=0) for r in results]
    for k in range(args.trials):
        print(f"{k:>5}" + "".join(f" {v[k]:>14.6g}" for v in rms))
    for res in results:
        k = res.trials_to(thr)
        print(f"{res.law}: first trial with {'mean ' if many else ''}RMS < 0.1 % of the reference level ({thr:g}):"
              f" {'never' if k is None else k}")
    name = f"{Path(args.law_file).stem}_tau{proc.tau}.png" if own is not None else f"case{args.case}_tau{args.tau}.png"
    _figure(results, f"{what}: {' vs '.join(laws)}", thr, out / name)
    bad = [res.law for res in results if np.any(res.diverged)]
    if bad:
        print(f"diverged: the last trial's RMS of the {' and the '.join(bad)} law is non-finite or above"
              f" {results[0].divergence_bound:g}", file=sys.stderr)
        return 3
    return 0

def _certify(args):
    import dataclasses

    from . import cases, certify, delay_margin
    from .model.files import load_process

    proc = load_process(args.process) if args.process else cases.injection_molding(tau=args.tau)
    if args.tau_range is not None:
        lo, _, hi = args.tau_range.partition(":")
        try:
            rng = (int(lo), int(hi or lo))
        except ValueError:
            raise ValueError(f"--tau-range: expected lo:hi (two integers), got {args.tau_range!r}") from None
        proc = dataclasses.replace(proc, tau_range=rng, delay_varies=args.varies)
    if args.law:
        law = _saved_law(args.law)
    else:
        law = cases.paper_gains(args.case, args.kind).with_tau(proc.tau)
    # the H-infinity level only when asked: it is the certificate's costliest part (most of 5 s at tau 10)
    cert = certify(proc, law, radius=args.radius, level=args.level)
    tau_c = law.design_tau(proc)
    print(f"{type(law).__name__} designed for delay {tau_c} on {proc.name or 'the process'}, radius {cert.radius:g}:"
          f" {'CERTIFIED' if cert.certified else 'NOT certified'}")
    for d, v in sorted(cert.delays.items()):
        print(f"  delay {d:>3}: {'certified' if v.certified else 'not certified':>13}  stability measure {v.rho:.4f}"
              f"  ({v.how}){'  ' + v.reason if v.reason else ''}")
    if cert.margin is not None:
        print(f"  margin of the certificate: {cert.margin:.3g}")
    if args.level:
        print("  H-infinity level d -> y at the law's delay: " + (f"{cert.gamma:.6g}" if cert.gamma is not None else
                                                                  "none certified"))
    if cert.destabilising is not None:
        print(f"  destabilising witness: Delta = {np.round(cert.destabilising, 4).tolist()}"
              + (f" at delay {cert.witness_delay}" if cert.witness_delay is not None else ""))
    if cert.witness_sequence is not None:
        seq = cert.witness_sequence
        print(f"  witness delay sequence d(t), t = 0..{len(seq) - 1} (repeated on every trial, the learning"
              f" diverges): {' '.join(map(str, seq))}")
    if not args.no_margin:      # searched around the law's delay, on the process at its nominal delay
        m = delay_margin(dataclasses.replace(proc, tau_range=None, delay_varies="constant"), law, radius=args.radius)
        print(f"  delay margin: {'none' if m.interval is None else f'{m.interval[0]}..{m.interval[1]}'}")
    return 0 if cert.certified else 1


def _reproduce(args):
    import time

    from .exceptions import DesignError
    from .paper.reproduce import reproduce

    _writable(args.out)
    t0 = time.perf_counter()
    try:
        r = reproduce(args.out, trials=args.trials, seed=args.seed, quick=args.quick,
                      progress=not args.no_progress, workers=args.workers, adaptive=args.adaptive)
    except DesignError as exc:
        print(f"error: a design failed ({exc.status}): {exc}", file=sys.stderr)
        return 1
    width = max(len(c["id"]) for c in r["claims"])
    print(f"Section 5 reproduced in {time.perf_counter() - t0:.1f} s; claims:")
    for c in r["claims"]:
        print(f"  {c['id']:<{width}}  {c['verdict']}")
    print(f"report: {Path(args.out) / 'report.md'}; numbers: {Path(args.out) / 'results.json'};"
          f" {len(r.get('figures', []))} figures")
    return 0


def _taus(text: str) -> list[int]:
    # "0:20" -> 0..20 (both ends), "0:20:2" -> 0, 2, .., 20, "4" -> [4], "0,4,10" -> those
    try:
        if ":" in text:
            parts = [int(p) for p in text.split(":")]
            if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] <= 0):
                raise ValueError
            taus = list(range(parts[0], parts[1] + 1, parts[2] if len(parts) == 3 else 1))
        else:
            taus = [int(p) for p in text.split(",")]
        if not taus or min(taus) < 0:
            # a negative delay ran every point as "error" and the command exited 0
            raise ValueError
        return taus
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected first:last[:step] or a comma list of delays >= 0 (integers),"
                                         f" got {text!r}") from None


def _radii(text: str) -> list[float]:
    # "0.05:1.5:20" -> 20 radii from 0.05 to 1.5 (numpy.linspace), "0.5" or "0.1,0.5" -> those
    try:
        if ":" in text:
            a, b, n = text.split(":")
            if int(n) < 1:
                raise ValueError
            return [float(v) for v in np.linspace(float(a), float(b), int(n))]
        return [float(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected first:last:count or a comma list of numbers, got {text!r}") from None


def _sweep(args):
    from matplotlib.figure import Figure

    from .model.files import load_process, process_factory
    from .paper.cases import injection_molding
    from .sweep import Sweep

    factory = process_factory(args.process) if args.process else injection_molding
    base = load_process(args.process) if args.process else injection_molding()
    if args.tau is None:                # your own process: its own delay; the paper's: 0, 4 and 10
        args.tau = [base.tau] if args.process else [0, 4, 10]
    alpha = base.alpha
    long = [t for t in args.tau if t > alpha]
    if long:                # refused before any work, not one error record per point
        raise ValueError(f"--tau: delays {long} are longer than the trial (alpha = {alpha} samples)")
    out = _writable(args.out)
    sweep = Sweep(factory, tau=args.tau, radius=args.radius, laws=args.laws.split(","),
                  disturbance=args.disturbance, realisations=args.realisations, trials=args.trials, seed=args.seed)
    client = None
    if args.scheduler:
        try:
            from distributed import Client      # the distributed extra
        except ImportError:
            raise ValueError("--scheduler needs dask's distributed: python -m pip install -e \".[distributed]\"")
        try:
            client = Client(args.scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            # a traceback with the library's internals said less than this, and only after 30 s
            raise ValueError(f"--scheduler {args.scheduler}: no dask scheduler answered there within 10 s"
                             f" ({type(exc).__name__}: {exc}); give its address as tcp://HOST:PORT") from None
    store = out / "sweep.jsonl"
    try:
        res = sweep.run(client=client, workers=None if client else args.workers, store=store,
                        progress=not args.no_progress)
    finally:
        if client is not None:
            client.close()
    print(f"{sweep}: {res}")
    fig = Figure(figsize=(5.5 * len(sweep.laws), 11), layout="constrained")
    res.plot("certified", "converged", "rms_final_mean", figure=fig)
    fig.savefig(out / "sweep.png", dpi=90)
    print(f"records: {store}; heat maps: {out / 'sweep.png'}")
    failed = [r for r in res.records if r["status"] == "error"]
    if failed and len(failed) == len(res.records):
        print(f"error: every point failed; the first: {failed[0].get('message', '')}", file=sys.stderr)
        return 1
    return 0


def _compile(args):
    # The four kernels a process can need: serial (a few realisations) and block (more), for
    # each law, and the range design's compiled search step. Every other run (delays, the augmented
    # structure, keep, draws) reuses their compiled signatures, so after this a fresh process starts at
    # once; numba keeps them in the package's __pycache__, or in the user's cache where that is read-only.
    import time

    from . import DirectILCLoop, ILCLoop, cases

    proc = cases.injection_molding(tau=2)
    loops = {"indirect": ILCLoop(proc, cases.paper_gains(2, "indirect")),
             "direct": DirectILCLoop(proc, cases.paper_gains(2, "direct"))}
    total = time.perf_counter()
    for law, loop in loops.items():
        for M, kernel in ((None, "one realisation"), (50, "Monte Carlo")):
            t0 = time.perf_counter()
            loop.run(2, realisations=M, uncertainty="fresh", disturbance="nonrepetitive", seed=0)
            print(f"{law} law, {kernel} kernel: {time.perf_counter() - t0:.1f} s")
    # the range design's judgement of its grid (design_over_delays), the one compiled step outside a run
    import numpy as np

    from .design.range_rank import _worst_rms

    t0 = time.perf_counter()
    _worst_rms((0.5,), np.eye(1), np.eye(4)[None], np.ones(4), 1, [(0.5, 1)])
    print(f"range design's search: {time.perf_counter() - t0:.1f} s")
    print(f"compiled (or loaded from numba's cache) in {time.perf_counter() - total:.1f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    # the name the user typed: the console script or the module
    prog = "ilc-control" if Path(sys.argv[0]).name == "ilc-control" else "python -m ilc_control"
    parser = argparse.ArgumentParser(prog=prog, description="ilc-control: ILC for batch processes with input delay")
    from . import __version__
    parser.add_argument("--version", action="version", version=f"ilc-control {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="simulate a case of the paper with its published gains")
    sim.add_argument("--case", type=int, choices=(1, 2, 3), default=1,
                     help="1: nominal; 2: uncertainty and a repetitive disturbance; 3: and a non-repetitive one")
    sim.add_argument("--tau", type=_count, default=4, help="input delay in samples (default 4)")
    sim.add_argument("--trials", type=_trials, default=30, help="trials to run (default 30)")
    sim.add_argument("--law", choices=("indirect", "direct", "both"), default="both",
                     help="which of the paper's laws to run (default both)")
    sim.add_argument("--uncertainty", choices=("none", "fixed", "repeated", "fresh"), default="none",
                     help="how kappa(t) varies: none, one constant (fixed), drawn once and repeated every"
                          " trial, or drawn afresh every trial (default none)")
    sim.add_argument("--realisations", type=_positive, default=1,
                     help="random realisations (repeated or fresh uncertainty, case 3); the mean RMS is"
                          " printed (default 1)")
    sim.add_argument("--kappa", type=float, default=None, help="kappa for --uncertainty fixed (default 0.5)")
    sim.add_argument("--seed", type=_seed, default=0, help="seed of the random draws (default 0)")
    sim.add_argument("--process", default=None,
                     help="your own process: a JSON file (ilc's process.to_dict()) or package.module:factory"
                          " (default: the paper's case at --tau)")
    sim.add_argument("--law-file", default=None,
                     help="your own law: a JSON file of law.to_dict() (default: the paper's gains of --case)")
    sim.add_argument("--disturbance", choices=("none", "repetitive", "nonrepetitive"), default=None,
                     help="the disturbance simulated (default: the one of --case)")
    sim.add_argument("--out", default="ilc-output", help="folder for the figure (default ilc-output)")
    sim.set_defaults(func=_simulate)
    rep = sub.add_parser("reproduce", help="design and simulate all of Section 5; write figures, report.md,"
                                          " results.json and the claims table")
    rep.add_argument("--out", default="ilc-reproduction", help="output folder (default ilc-reproduction)")
    rep.add_argument("--trials", type=int, default=None, help="trials per run (default 30, 8 with --quick)")
    rep.add_argument("--seed", type=_seed, default=0, help="seed of the random draws (default 0)")
    rep.add_argument("--quick", action="store_true", help="few trials and realisations, low-resolution figures")
    rep.add_argument("--no-progress", action="store_true", help="no progress bar")
    rep.add_argument("--workers", type=int, default=None,
                     help="processes for the certificates' radii (default: every core; 1: none)")
    rep.add_argument("--adaptive", action=argparse.BooleanOptionalAction, default=None,
                     help="the adaptive experiment on every true delay of fig. 18 (default: in the full run, not"
                          " with --quick)")
    rep.set_defaults(func=_reproduce)
    sw = sub.add_parser("sweep", help="design, certify and simulate the case study over delays and radii;"
                                      " resumes from the records already in --out")
    sw.add_argument("--tau", type=_taus, default=None, help="delays: first:last[:step] or a,b,c (default 0,4,10;"
                                                              " with --process its own)")
    sw.add_argument("--process", default=None,
                    help="your own process: a JSON file (ilc's process.to_dict()) or package.module:factory, a"
                         " function of tau (default: the paper's injection-molding case)")
    sw.add_argument("--radius", type=_radii, default=[0.1, 0.3, 0.5],
                    help="uncertainty radii: first:last:count or a,b,c (default 0.1,0.3,0.5)")
    sw.add_argument("--laws", default="indirect,direct", help="indirect, direct or both (default indirect,direct)")
    sw.add_argument("--disturbance", choices=("none", "repetitive", "nonrepetitive"), default="repetitive",
                    help="designed for and simulated with (default repetitive)")
    sw.add_argument("--realisations", type=int, default=50, help="Monte-Carlo realisations per point (default 50)")
    sw.add_argument("--trials", type=int, default=30, help="trials per realisation (default 30)")
    sw.add_argument("--seed", type=_seed, default=0, help="seed the points' seeds are spawned from (default 0)")
    sw.add_argument("--workers", type=int, default=None, help="local worker processes (default: the CPUs)")
    sw.add_argument("--scheduler", default=None, help="address of a dask scheduler to run the points on")
    sw.add_argument("--out", default="ilc-sweep", help="folder for sweep.jsonl and sweep.png (default ilc-sweep)")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.set_defaults(func=_sweep)
    cer = sub.add_parser("certify", help="certify a law for the loop that runs (a saved law on a process file, or"
                                         " the paper's gains); exit 0 if certified, 1 if not")
    cer.add_argument("--process", default=None,
                     help="a process file (JSON of ilc.process_to_dict) or package.module:factory (default: the"
                          " paper's case at --tau)")
    cer.add_argument("--law", default=None, help="a saved law (JSON of law.to_dict()); default the paper's gains")
    cer.add_argument("--case", type=int, choices=(1, 2, 3), default=1, help="the paper's case without --law")
    cer.add_argument("--kind", choices=("indirect", "direct"), default="indirect", help="the paper's law without --law")
    cer.add_argument("--tau", type=_count, default=4, help="the paper's process's delay without --process (default 4)")
    cer.add_argument("--radius", type=float, default=None, help="||Delta|| <= radius (default the process's)")
    cer.add_argument("--tau-range", default=None, help="lo:hi, the delays the plant may have (default the process's)")
    cer.add_argument("--varies", choices=("constant", "trial", "sample"), default="constant",
                     help="with --tau-range: how the delay varies (default constant)")
    cer.add_argument("--no-margin", action="store_true", help="do not search the delay margin")
    cer.add_argument("--level", action="store_true",
                     help="also certify and print the H-infinity level from the disturbance to the output (slower)")
    cer.set_defaults(func=_certify)
    comp = sub.add_parser("compile", help="compile the simulation kernels into numba's cache (once per install:"
                                         " later processes start at once)")
    comp.set_defaults(func=_compile)
    add_machine_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, RuntimeError, OSError, MemoryError) as exc:
        # every error of the toolbox is one of these (its own types subclass them): one line, no traceback
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
