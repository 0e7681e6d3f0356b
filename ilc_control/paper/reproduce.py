"""Reproduce Section 5 of the paper end to end: designs, simulations, figures, report, claims.

``reproduce(out)`` designs the indirect law (Theorem 1 with Theorems 2, 3, 4) and the
direct law ((66), (68), (70)) with the corrected LMIs for Cases 1-3, simulates them and
the paper's published gains on the causal delayed loop (Case 3 for tau = 4 and 10),
under every uncertainty mode of ERRATA C5, judges the claims of Section 5
(:mod:`ilc_control.claims`) and writes ``results.json``, ``report.md`` and the figures.
"""

from __future__ import annotations

import json
import platform
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._blas import blas_threads_limited
from .._progress import quiet
from .._workers import pool_initializer
from .._validation import as_int
from ..sim import DirectILCLoop, ILCLoop, TrialResult
from ..sim.metrics import trials_to
from . import cases, claims
from ..exceptions import DivergenceWarning
from .certified import MAP_TAUS, bound_tasks, certified_tasks, longest_first, radius_map_tasks, run_tasks, timed
from .delay_errors import DELAY_TRIALS, delay_errors, range_key, range_tasks
from .designs import design_all
from .specs import FIGURE_MODE, SimSpec, simulation_specs

__all__ = ["reproduce", "Settings", "SCHEMA"]

SCHEMA = "ilc-control/reproduce/1"


@dataclass(frozen=True)
class Settings:
    trials: int = 30
    seed: int = 0
    realisations: int = 50
    quick: bool = False

    @classmethod
    def make(cls, *, trials: int | None = None, seed: int = 0, quick: bool = False,
             realisations: int | None = None) -> Settings:
        trials = as_int("trials", trials if trials is not None else (8 if quick else 30), minimum=2)
        realisations = as_int("realisations", realisations if realisations is not None else (3 if quick else 50),
                              minimum=1)
        return cls(trials=trials, seed=as_int("seed", seed), realisations=realisations, quick=bool(quick))


def _finite(x: Any) -> Any:
    """JSON has no inf or nan: write them as null (and say so in the schema)."""
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    return x


def _summary(spec: SimSpec, res: TrialResult, ref: float) -> dict[str, Any]:
    rms = res.rms
    mean = rms.mean(axis=0)
    last = min(5, res.trials)
    return {
        "case": spec.case, "law": spec.law, "gains": spec.gains, "tau": spec.tau, "uncertainty": spec.mode,
        "kappa": spec.kappa, "disturbance": res.disturbance, "model": spec.model, "realisations": res.realisations,
        "rms_mean": mean.tolist(), "rms_min": rms.min(axis=0).tolist(), "rms_max": rms.max(axis=0).tolist(),
        "trials_to": {"1%": trials_to(mean, 0.01 * ref, sustained=True),
                      "0.1%": trials_to(mean, 0.001 * ref, sustained=True)},
        "final_rms_mean": float(mean[-last:].mean()),
        "final_rms_max": float(rms[:, -1].max()),
        "bounded": bool(np.all(np.isfinite(rms)) and rms[:, -1].max() < ref),
    }


def simulate_all(objects: dict, settings: Settings,
                 progress: Any = None) -> tuple[dict[SimSpec, TrialResult], dict[str, Any]]:
    """Every simulation of :func:`simulation_specs`; returns the results by spec and their JSON summaries.

    ``progress(text)``, if given, is called as each simulation starts (the progress bar's label and
    step: one step per simulation, so that the bar moves and its estimate of the time left holds)."""
    procs = {tau: cases.injection_molding(tau=tau) for tau in (4, 10)}
    ref = procs[4].reference_level
    results, summaries = {}, {}
    for spec in simulation_specs():
        if progress is not None:
            progress(f"simulating {spec.key}")
        g = cases.paper_gains(spec.case, spec.law) if spec.gains == "paper" else objects[(spec.case, spec.law)]
        Loop = ILCLoop if spec.law == "indirect" else DirectILCLoop
        random = spec.mode in ("repeated", "fresh") or spec.disturbance == "nonrepetitive"
        with np.errstate(over="ignore", invalid="ignore"), warnings.catch_warnings():
            # the report gives every RMS and its trials-to verdicts; a warning per run adds nothing
            warnings.simplefilter("ignore", DivergenceWarning)
            res = Loop(procs[spec.tau], g).run(trials=settings.trials, uncertainty=spec.mode, kappa=spec.kappa,
                                               disturbance=spec.disturbance,
                                               realisations=settings.realisations if random else 1,
                                               seed=settings.seed, model=spec.model)
            results[spec] = res
            summaries[spec.key] = _summary(spec, res, ref)
    return results, summaries


def _start(tasks: list, workers: int) -> tuple[Any, dict]:
    """A pool for the certificates (independent of the simulations and figures), started before the
    designs with the ``tasks`` that need none: its processes start (imports, kernels from numba's
    cache) while this one designs."""
    if workers <= 1:
        return None, {}
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    # one BLAS thread per worker (and in this process while the pool runs), workers that exit with it
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=pool_initializer)
    return pool, _submit(pool, tasks, {})


def _submit(pool: Any, tasks: list, submitted: dict) -> dict:
    if pool is not None:
        submitted.update({name: pool.submit(timed, fn) for name, fn in longest_first(tasks) if name not in submitted})
    return submitted


def _settings_record(settings: Settings, proc: Any) -> dict[str, Any]:
    return {"trials": settings.trials, "seed": settings.seed, "realisations": settings.realisations,
            "quick": settings.quick, "reference_level": proc.reference_level,
            "thresholds": {"1%": 0.01 * proc.reference_level, "0.1%": 0.001 * proc.reference_level},
            "figure_uncertainty_mode": FIGURE_MODE, "python": platform.python_version()}


def reproduce(out: str | Path = "ilc-reproduction", *, trials: int | None = None, seed: int = 0,
              quick: bool = False, realisations: int | None = None, progress: bool = True,
              figures: bool = True, workers: int | None = None, adaptive: bool | None = None) -> dict[str, Any]:
    """Run the whole reproduction and write ``results.json``, ``report.md`` and the figures.

    ``adaptive``: run the adaptive experiment (``Experiment(..., adapt_delay=True)``) on a plant of every
    true delay of fig. 18, drawn there beside the paper's laws and the range laws (about 22 s of a worker);
    default: in the full run, not in a quick one.

    ``workers``: processes that compute the certified-radius table and the radius map (the
    radii, most of the time) while this one simulates and draws; default every core this
    process may use, 1 to run everything here. The numbers do not depend on it.

    Returns the results dictionary (the content of ``results.json``).
    """
    # One sequence on purpose: what overlaps what is the order of its lines (the pool starts before
    # the designs, the simulations' figures are drawn while it computes the certificates).
    from tqdm.auto import tqdm

    if adaptive is not None and not isinstance(adaptive, bool):
        raise TypeError(f"adaptive: expected True, False or None (the full run's default), got {adaptive!r}")
    settings = Settings.make(trials=trials, seed=seed, quick=quick, realisations=realisations)
    adaptive = not settings.quick if adaptive is None else adaptive
    from ..sim.engine import default_threads
    workers = default_threads() if workers is None else as_int("workers", workers, minimum=1)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    proc = cases.injection_molding(tau=4)
    delay_trials = max(settings.trials, DELAY_TRIALS)
    ranges = range_tasks(delay_trials, quick=settings.quick, adaptive=adaptive)
    table_steps = 2 + (4 if quick else 12) * 3 + len(MAP_TAUS[bool(quick)][0]) + len(ranges)
    # 18 design steps, one per simulation, the table's and the map's, the figures
    bar = tqdm(total=19 + len(simulation_specs()) + table_steps + (17 if figures else 0), desc="reproduce",
               disable=not progress, unit="step")
    timings = {}

    def step(name, fn):
        bar.set_postfix_str(name[:40])
        t = time.perf_counter()
        value = fn()
        timings[name] = time.perf_counter() - t
        bar.update(1)
        return value

    pool = limit = None
    muted = quiet()     # the reproduction's bar counts its steps; the designs inside show none of their own
    muted.__enter__()
    try:
        pool, submitted = _start(bound_tasks(quick=settings.quick) + ranges, workers)
        if pool is not None:
            limit = blas_threads_limited(1)     # the workers fill the cores (ilc_control._blas)
        designs, paper, objects = design_all(proc, step)
        (cert_tasks, cert_table), (map_tasks, map_table) = (certified_tasks(objects, quick=settings.quick),
                                                            radius_map_tasks(objects, quick=settings.quick))
        _submit(pool, cert_tasks + map_tasks, submitted)
        started: list[str] = []
        worked: dict[str, float] = {}

        def one_simulation(text: str) -> None:
            if started:                 # the one before has finished
                bar.update(1)
            started.append(text)
            bar.set_postfix_str(text[:40])

        t_sims = time.perf_counter()
        sims, summaries = simulate_all(objects, settings, one_simulation)
        if started:
            bar.update(1)
        timings["simulations"] = time.perf_counter() - t_sims
        # the simulations' figures while the pool computes the certificates (the radius map's last)
        drawing = None
        if figures:
            from .figures import start_figures
            drawing = start_figures(sims, out, settings, step)
        results = {
            "schema": SCHEMA,
            "settings": _settings_record(settings, proc),
            "designs": designs,
            "paper": {"gains": paper, "levels": {f"case{c}": v for c, v in cases.PAPER_LEVELS.items()}},
            "simulations": summaries,
            "certified": cert_table(run_tasks(cert_tasks, step, submitted, worked)),
            "radius_map": map_table(run_tasks(map_tasks, step, submitted, worked)),
            "delay_errors": step("the laws on plants of other delays", lambda: delay_errors(
                objects, delay_trials, {range_key(row["tau"], row["kind"]): row
                                        for row in run_tasks(ranges, step, submitted, worked).values()})),
        }
        clean = _finite(results)
        # verdicts from the very numbers written to results.json (non-finite -> null)
        clean["claims"] = claims.evaluate(clean)
        if drawing is not None:
            from .figures import finish_figures
            clean["figures"] = finish_figures(drawing, clean["radius_map"], clean["delay_errors"])
        # a pooled task's time is its worker's, not the wait for its result (near 0 when it finished early)
        clean["timings_s"] = {k: round(worked.get(k, v), 4) for k, v in timings.items()}
        clean["elapsed_s"] = round(time.perf_counter() - t0, 3)
        (out / "results.json").write_text(json.dumps(clean, indent=1, allow_nan=False))
        from .report import write_report
        write_report(clean, out / "report.md")
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        if limit is not None:
            limit.restore_original_limits()
        muted.__exit__(None, None, None)
        bar.close()
    return clean
