"""The command line's shared pieces, and its commands for a machine: ``machine`` serves a simulated
injection-molding machine over OPC UA, ``run`` learns on a machine (simulated or real) over OPC UA."""

from __future__ import annotations

import argparse
import signal
import time
from pathlib import Path
from typing import Any

__all__ = ["add_machine_commands"]


def _bounded_int(minimum: int, what: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value
    return parse


_count = _bounded_int(0, "a non-negative integer")
_positive = _bounded_int(1, "a positive integer")
_trials = _bounded_int(2, "at least 2 trials")


def _writable(folder: str) -> Path:
    """The output folder, created and checked writable before any work is done."""
    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".ilc-control-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"--out {folder}: cannot write there ({exc.strerror or exc})") from exc
    return out


def _figure(results, title, threshold, path):
    """The first result's signals above, every result's RMS below, saved to ``path``."""
    # A bare Figure needs no GUI backend and leaves pyplot's global state alone.
    from matplotlib.figure import Figure

    from .plot import plot_result, plot_rms

    fig = Figure(figsize=(11, 7), layout="constrained")
    top, bottom = fig.subfigures(2, 1)
    plot_result(results[0], figure=top)
    ax = bottom.subplots()
    plot_rms(results, ax=ax, threshold=threshold)
    ax.set_title(title, fontsize="medium")
    fig.savefig(path, dpi=110)
    print(f"figure saved to {path}")


def _saved_law(path: str):
    """A law saved as ``json.dumps(law.to_dict())``."""
    import json

    from . import law_from_dict

    try:
        return law_from_dict(json.loads(Path(path).read_text()))
    except OSError as exc:
        raise ValueError(f"law file {path}: cannot read it ({exc.strerror or exc})") from exc
    except json.JSONDecodeError as exc:
        raise ValueError(f"law file {path}: not JSON ({exc.msg}, line {exc.lineno})") from exc


def _law_and_process(args: argparse.Namespace):
    from .model.files import load_process
    from .paper import cases

    proc = load_process(args.process) if args.process else cases.injection_molding(tau=args.tau)
    law = _saved_law(args.law) if args.law else cases.paper_gains(args.case, "indirect")
    return law, proc


def _machine(args: argparse.Namespace) -> int:
    from .deploy.machine import SimulatedMachine
    from .model.plant import add_input_delay

    law, proc = _law_and_process(args)
    delay = proc.tau if args.delay is None else args.delay
    limits = {} if args.u_limit is None else {"u_min": -args.u_limit, "u_max": args.u_limit}
    machine = SimulatedMachine(proc, law, add_input_delay(proc.plant, delay), noise=args.noise,
                               address=args.address, cycle_time=args.cycle_time, **limits)
    print(f"simulated machine at {machine.address} (tau = {delay}, noise {args.noise:g}); serving until"
          " stopped (Ctrl-C or SIGTERM)", flush=True)
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    try:
        while not stop["now"]:
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    machine.stop()
    print(f"stopped after {machine.cycles} cycle(s)")
    return 0


def _run(args: argparse.Namespace) -> int:
    from .deploy.experiment import Experiment
    from .deploy.opcua import OpcUaPlant

    law, proc = _law_and_process(args)
    out = _writable(args.out)
    limits = {} if args.u_limit is None else {"u_min": -args.u_limit, "u_max": args.u_limit}
    plant = OpcUaPlant(args.address, timeout=args.timeout)
    ex = Experiment(law, proc, plant, store=args.store, **limits)
    try:
        res = ex.run(args.trials, progress=not args.no_progress,
                     callback=lambda k, rms, rt: print(f"cycle {k}: RMS {rms:.6g}", flush=True))
    finally:
        plant.close()
    _figure([res], f"learning on {args.address}: {len(res.rms)} cycle(s)", None, out / "run.png")
    print(f"RMS {res.rms[0]:.6g} -> {res.rms[-1]:.6g} over {len(res.rms)} cycle(s); {res.status}")
    return 0 if res.status == "ok" else 1


def add_machine_commands(sub: Any) -> None:
    """The ``machine`` and ``run`` subcommands (``sub``: the parser's ``add_subparsers()``)."""
    for name, help_, func in (
            ("machine", "serve a simulated injection-molding machine over OPC UA (its inner loop runs the law within a"
                        " cycle, as the exported code does) until stopped", _machine),
            ("run", "learn on a machine over OPC UA, cycle by cycle: write the set-point profile, run the cycle,"
                    " read the traces; the RMS per cycle, the store and a figure", _run)):
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("--process", default=None, help="a process file (JSON of ilc.process_to_dict) or"
                       " package.module:factory (default: the paper's case at --tau)")
        p.add_argument("--law", default=None, help="a saved indirect law (JSON of law.to_dict()); default the"
                       " paper's gains of --case")
        p.add_argument("--case", type=int, choices=(1, 2, 3), default=1, help="the paper's case without --law")
        p.add_argument("--tau", type=_count, default=4, help="the paper's process's delay without --process")
        p.add_argument("--u-limit", type=float, default=None, help="actuator limits +-U (default none)")
        if name == "machine":
            p.add_argument("--delay", type=_count, default=None, help="the machine's true input delay in samples"
                           " (default the process's)")
            p.add_argument("--noise", type=float, default=0.0, help="measurement noise, standard deviation")
            p.add_argument("--address", default=None, help="opc.tcp://host:port/path (default a free port on"
                           " 127.0.0.1)")
            p.add_argument("--cycle-time", type=float, default=0.0, help="seconds a cycle takes (default 0)")
        else:
            p.add_argument("--address", required=True, help="the machine's opc.tcp:// address")
            p.add_argument("--trials", type=_trials, default=30, help="cycles to learn over (default 30)")
            p.add_argument("--store", default=None, help="a JSON-lines store: the run resumes from it")
            p.add_argument("--timeout", type=float, default=10.0, help="seconds per request (default 10)")
            p.add_argument("--out", default="ilc-run", help="folder for the figure (default ilc-run)")
            p.add_argument("--no-progress", action="store_true", help="no progress bar")
        p.set_defaults(func=func)
