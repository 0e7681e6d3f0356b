"""Experiments on the plant you have: a designed law, trial after trial, on any plant.

:class:`Experiment` runs a :class:`~ilc_control.Runtime` against

* a python-control ``StateSpace``, discrete with the process's sample time, or continuous (then
  sampled with a zero-order hold by python-control);
* a python-control ``NonlinearIOSystem``, discrete, or continuous (integrated over each sample with
  the input held, by scipy's ``solve_ivp``);
* any object with ``reset() -> y(0)`` and ``step(u) -> y(t + 1)`` (a rig's driver, a co-simulation).

The input delay is the process's: the experiment delays every command by ``tau`` samples, unless
``contains_delay=True`` says the plant has it already (a rig's dead time, ``process.delayed_plant``);
then the commands issued before the trial are sent to it, at rest, before the trial starts.

With ``store=``, every finished trial (its signals and the learning state) is appended to a JSON-lines
file and fsynced; running again resumes after the last complete trial, computing nothing twice, and
refuses a store of another experiment.
"""

from __future__ import annotations

from collections import deque
from contextlib import nullcontext
from pathlib import Path
from typing import Any, Callable

import numpy as np

import warnings

from .._validation import as_int, as_positive_float, choice
from .._jsonl import Lock
from .._progress import quiet
from ..exceptions import DelayMismatchError, DimensionError, ModelWarning, StoreWarning, UnsafeCommandError
from ..sim.results import TrialResult
from .plants import as_plant, fingerprint, profile
from .watchdog import Watched
from .runtime import Runtime
from .store import append_record, experiment_identity, read_store
from .adapt import check_adaptable, switch_law
from .per_delay import per_delay_learning
from .cycles import check_cycle_plant, cycle_trial
from .watch import DelayFlag, DelayWatch

#: what the delay watch does on a flag
WATCH_ACTIONS = ("warn", "stop")

__all__ = ["Experiment", "as_plant"]

#: 2: every line sealed with its checksum, the plant and a callable noise identified by their content
STORE_SCHEMA = 2


# -- the experiment ------------------------------------------------------------------------------


class Experiment:
    """A designed law run trial after trial on a plant.

    Parameters
    ----------
    law : IndirectLaw or DirectLaw, or a design result carrying one
    process : BatchProcess
        The model the law was designed on: delay, trial length, reference.
    plant : control.StateSpace, control.NonlinearIOSystem, or an object with reset() and step(u)
        The plant the law runs on (see the module's text).
    noise : float or callable, optional
        Measurement noise: the standard deviation of white Gaussian noise added to every measured
        output, or ``noise(rng, t) -> array`` (``rng`` a numpy ``Generator`` seeded per trial from
        ``seed``, so a resumed experiment draws the same noise).
    seed : int
    store : str or Path, optional
        A JSON-lines file the trials are appended to; the experiment resumes from it.
    contains_delay : bool
        The plant delays its input by ``tau`` itself.
    u_offset, y_offset : number, sequence or (channels, T) array, optional
        The operating point of a model in deviation variables: the plant receives ``u_offset + u``,
        the law sees ``y - y_offset``.
    x0, params : optional
        Initial state and parameters of a python-control plant (default zero, and its own).
    u_min, u_max, feedback_trial0 :
        As :class:`~ilc_control.Runtime`.
    watch_delay : {None, "warn", "stop"}
        Watch, within every trial, whether the plant's delay is the law's
        (:mod:`ilc_control.deploy.watch`; every input and output). ``"warn"``: a :class:`ModelWarning` naming the
        likely delay, the flag kept in :attr:`flags` and the stored record; ``"stop"``: also from the
        flagged sample on the plant receives zero commands (``u_offset``) to the end of the trial, the
        trial is neither learnt from nor stored, the runtime is back where the trial began, and
        :meth:`run` returns the completed trials (``result().status`` says why).
    adapt_delay : bool
        Start with ``law`` (certified over the process's ``tau_range``), estimate the plant's delay
        from the first trial with commands, then run a law designed and certified for that delay
        (:mod:`ilc_control.deploy.adapt`); the switch is in :attr:`switch` and the store.
    learn_per_delay : bool
        A delay that changes from trial to trial: the set-point learnt per delay, each trial's delay
        named from its records (:mod:`ilc_control.deploy.per_delay`; an indirect law certified within
        the trial over the process's ``tau_range``); ``experiment.per_delay.named`` after each trial.
    step_timeout : float, optional
        Seconds the plant has to answer each ``reset()`` and ``step(u)`` (a rig that stops answering):
        its calls then run in a worker thread, and one that does not answer in time aborts the trial
        (``TimeoutError`` in :attr:`aborted`; the completed trials stay, the next ``run`` repeats it).
        A call still running is refused at once, not queued behind. The handoff to the thread costs
        about 0.1 ms per call (measured in ``benchmarks/bench_runtime.py``).

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> exp = ilc.Experiment(ilc.cases.paper_gains(1, "indirect"), proc, proc.plant)
    >>> res = exp.run(4)
    >>> res.trials_to(1e-3, relative=True)
    3
    """

    def __init__(self, law: Any, process: Any, plant: Any, *, noise: Any = None, seed: int = 0,
                 store: str | Path | None = None, contains_delay: bool = False, u_offset: Any = None,
                 y_offset: Any = None, x0: Any = None, params: dict | None = None, u_min: Any = None,
                 u_max: Any = None, feedback_trial0: bool = False, watch_delay: str | None = None,
                 adapt_delay: bool = False, step_timeout: float | None = None, learn_per_delay: bool = False) -> None:
        # long because every argument is checked here, before anything runs or a store is touched
        self.runtime = Runtime(law, process, u_min=u_min, u_max=u_max, feedback_trial0=feedback_trial0)
        if watch_delay is not None:
            choice("watch_delay", watch_delay, WATCH_ACTIONS)
        self.watch_delay = watch_delay
        #: every trial the watch flagged, in order (a stored experiment's are read back with its trials)
        self.flags: list[dict[str, Any]] = []
        #: why the last run ended early: a trial aborted (the plant raised, an unsafe command), or the
        #: record of the trial whose output went non-finite (kept out of the store)
        self.aborted: str | None = None
        self._tail: dict[str, Any] | None = None
        #: the flag that stopped the last run (None if it ran to the end)
        self.stopped: dict[str, Any] | None = None
        self.process = process
        #: a machine that runs its cycles itself (OpcUaPlant): sent a profile, it returns the cycle's traces
        self.cycle_level = bool(getattr(plant, "cycle_level", False))
        if self.cycle_level:
            check_cycle_plant(plant, self.runtime, noise=noise, u_offset=u_offset, y_offset=y_offset, x0=x0,
                              params=params, step_timeout=step_timeout, watch_delay=watch_delay,
                              adapt_delay=adapt_delay or None, learn_per_delay=learn_per_delay or None)
        self.plant = plant if self.cycle_level else as_plant(plant, process, x0=x0, params=params)
        for name in ("ninputs", "noutputs"):
            want = process.n_inputs if name == "ninputs" else process.n_outputs
            have = getattr(self.plant, name, want)
            if have != want:
                raise DimensionError(f"plant: expected {want} {name[1:]} (the process's), got {have}")
        if not isinstance(contains_delay, bool):
            raise TypeError(f"contains_delay: expected True or False, got {contains_delay!r}")
        self.contains_delay = contains_delay
        tau_law = self.runtime.law.design_tau(process)
        if not contains_delay and tau_law != process.tau and not self.cycle_level:
            # without its own delay the plant gets the commands through a register of the law's length
            raise DelayMismatchError(
                f"contains_delay=False delays the commands by the law's own delay (tau = {tau_law}); the process's"
                f" nominal delay is {process.tau}. Give the plant its delay (a rig's dead time, or"
                f" ilc.add_input_delay(plant, {process.tau})) and pass contains_delay=True")
        if noise is not None and not callable(noise):
            noise = as_positive_float("noise", noise, allow_zero=True)
        self.noise = noise
        self.seed = as_int("seed", seed, minimum=0)
        T = process.samples
        self.u_offset = profile("u_offset", u_offset, process.n_inputs, T)
        self.y_offset = profile("y_offset", y_offset, process.n_outputs, T)
        self.store = None if store is None else Path(store)
        self._trials: list[dict] = []
        self._plant_name = type(plant).__name__
        self._plant_id = fingerprint(self.plant)
        if self.store is not None and self._plant_id is None:
            warnings.warn(f"store: the plant {self._plant_name} has no fingerprint() method, so a resume of {self.store}"
                          " cannot check that it is the same plant (only its class is stored); give it a"
                          " fingerprint() returning what identifies it (its parameters, a serial number)",
                          StoreWarning, stacklevel=2)
        if step_timeout is not None:
            # the rig's every answer awaited at most this long (a worker thread; ilc_control.deploy.watchdog)
            self.plant = Watched(self.plant, as_positive_float("step_timeout", step_timeout), self._plant_name)
        if not isinstance(adapt_delay, bool):
            raise TypeError(f"adapt_delay: expected True or False, got {adapt_delay!r}")
        self.adapt_delay = adapt_delay
        if adapt_delay:
            check_adaptable(process, self.runtime)
        self.per_delay = per_delay_learning(process, self.runtime, learn_per_delay, adapt_delay)
        #: the law switched to, and after which trial (None until then)
        self.switch: dict[str, Any] | None = None
        self._identity = experiment_identity(self, STORE_SCHEMA)

    # -- the store ---------------------------------------------------------------------------------
    def identity(self) -> dict[str, Any]:
        """What a store must match to be resumed: the law it started with, the process, the noise and
        offsets (and, for an adapting experiment, that it adapts)."""
        return dict(self._identity)

    def _load(self) -> None:
        assert self.store is not None
        records = read_store(self.store, self.identity())
        self._trials = records
        self.flags = [r["flag"] for r in records if "flag" in r]
        self.switch = next(({"after_trial": r["trial"], **r["switch"]} for r in records if "switch" in r), None)
        if records:
            self.runtime = Runtime.from_state(records[-1]["state"], self.process)
        if self.per_delay is not None:
            self.per_delay.restore(records)

    # -- running -------------------------------------------------------------------------------------
    def _noise(self, rng: np.random.Generator, t: int, p: int) -> np.ndarray:
        if self.noise is None:
            return np.zeros(p)
        if callable(self.noise):
            return np.asarray(self.noise(rng, t), dtype=float).reshape(p)
        return self.noise * rng.standard_normal(p)

    def _output(self, value: Any, where: str) -> np.ndarray:
        """A plant's output as ``p`` real numbers, or a typed error naming the plant and the sample."""
        arr = np.asarray(value)
        if arr.dtype.kind not in "fiu":
            raise TypeError(f"plant {self._plant_name}: {where} returned {arr.dtype} values ({value!r:.60}), expected"
                            f" {self.runtime.p} real number(s)")
        arr = arr.astype(float).reshape(-1)
        if arr.shape != (self.runtime.p,):
            raise DimensionError(f"plant {self._plant_name}: {where} returned shape {np.shape(value)}, expected"
                                 f" {self.runtime.p} output value(s)")
        return arr

    def _one_trial(self) -> dict:
        rt, plant, T = self.runtime, self.plant, self.process.samples
        k = rt.trial
        try:
            return cycle_trial(rt, plant, k) if self.cycle_level else self._trial_on(rt, plant, T, k)
        except UnsafeCommandError as exc:       # the runtime aborted the trial itself
            return {"trial": k, "aborted": str(exc)}
        except (DimensionError, TypeError):     # a plant's output of the wrong shape or type: said as it is
            if rt.t is not None:
                rt.abort_trial()
            raise
        except Exception as exc:                # the plant (a rig's driver) raised: abort, keep what is done
            if rt.t is not None:
                rt.abort_trial()
            return {"trial": k, "aborted": f"the plant raised {type(exc).__name__}: {exc}"}

    def _trial_on(self, rt: Runtime, plant: Any, T: int, k: int) -> dict:
        # long: one pass over the samples, the plant's checks inline; then the adaptive switch, the learning per delay
        rng = np.random.default_rng([self.seed, k])
        y_out, u_out = np.zeros((T, rt.p)), np.zeros((T, rt.m))
        setpoint = rt.setpoint          # the profile this trial uses (learnt when the last one ended)
        y = self._output(plant.reset(), "reset()")
        early = rt.begin_trial()
        # the commands on their way: those issued before the trial reach the plant at t = 0 .. tau - 1
        line: deque = deque(early)
        y_before = [y - self.y_offset[0]] * early.shape[0]        # the plant at rest before the trial
        if self.contains_delay:
            # the plant delays them itself: sent at rest, before the trial (its own samples -tau .. -1)
            for j in range(early.shape[0]):
                y = self._output(plant.step(self.u_offset[0] + early[j]), f"step() at t = {j - early.shape[0]}")
                if j + 1 < early.shape[0]:
                    y_before[j + 1] = y - self.y_offset[0]
        watch = flag = None
        if self.watch_delay is not None:
            watch = DelayWatch(self.process, rt.law.design_tau(self.process))
            watch.begin(early, np.array(y_before).reshape(early.shape[0], rt.p))
        zero = np.zeros(rt.m)
        issued, seen = [*early], [*y_before]          # from t = -tau: what an adaptation estimates from
        for t in range(T):
            y_out[t] = y
            if not np.all(np.isfinite(y)):          # the plant blew up: the trial so far, marked diverged
                rt.abort_trial()
                y_out[t:], u_out[t:] = np.nan, np.nan
                return {"trial": k, "diverged": t, "rms": float("inf"), "outputs": y_out.T.tolist(),
                        "inputs": u_out.T.tolist(), "setpoints": None if setpoint is None else setpoint.tolist()}
            measured = y - self.y_offset[t] + self._noise(rng, t, rt.p)
            seen.append(measured)
            if flag is not None and self.watch_delay == "stop":
                u = arriving = zero                 # fail safe: nothing more from the law this trial
            else:
                u = rt.step(measured)
                line.append(u)
                arriving = line.popleft()       # u(t - tau): what acts on the plant now
                if watch is not None and flag is None and (est := watch.sample(t, measured, u)) is not None:
                    flag = DelayFlag(trial=k, t=t, law_tau=watch.tau_c, estimate=est, action=str(self.watch_delay))
                    warnings.warn(flag.message + ("; the experiment stops, zero commands to the end of the trial"
                                                  if self.watch_delay == "stop" else ""), ModelWarning, stacklevel=5)
                    if self.watch_delay == "stop":
                        u = arriving = zero
            u_out[t] = arriving
            issued.append(u)
            sent = u if self.contains_delay else arriving
            y = self._output(plant.step(self.u_offset[t] + sent), f"step() at t = {t}")
        if flag is not None and self.watch_delay == "stop":
            rt.abort_trial()                        # not learnt from: as if not begun
            return {"trial": k, "stopped": flag.to_dict()}
        rms = rt.end_trial()
        rec = {"trial": k, "rms": rms, "outputs": y_out.T.tolist(), "inputs": u_out.T.tolist(),
               "setpoints": None if setpoint is None else setpoint.tolist(), "state": rt.state()}
        if flag is not None:
            rec["flag"] = flag.to_dict()
        if self.adapt_delay and self.switch is None:
            new, why = switch_law(self.process, rt, np.array(issued).reshape(-1, rt.m),
                                  np.array(seen).reshape(-1, rt.p))
            if new is not None:
                self.runtime, rec["switch"], rec["state"] = new, why, new.state()
                self.switch = {"after_trial": k, **why}
        if self.per_delay is not None:
            self.runtime, rec["per_delay"] = self.per_delay.after_trial(
                rt, setpoint, np.array(issued).reshape(-1, rt.m), np.array(seen).reshape(-1, rt.p))
            rec["state"] = self.runtime.state()
        return rec

    def run(self, trials: int, *, progress: bool = False,
            callback: Callable[[int, float, Runtime], Any] | None = None) -> TrialResult:
        """Run until ``trials`` trials are done (those in the store are read back, not run again).

        ``callback(trial, rms, runtime)`` is called after each trial run here. Returns the
        :class:`~ilc_control.TrialResult` of every trial: RMS, signals, ``response(k)``.
        """
        trials = as_int("trials", trials, minimum=1)
        if self.store is None:
            return self._run(trials, progress, callback)
        with Lock(self.store):          # one writer at a time; released however this run ends
            return self._run(trials, progress, callback)

    def _run(self, trials: int, progress: bool, callback: Callable[[int, float, Runtime], Any] | None) -> TrialResult:
        self.stopped = self.aborted = self._tail = None
        if self.store is not None:
            self._load()
        todo = range(len(self._trials), trials)
        bar = None
        if progress and len(todo):
            from tqdm.auto import tqdm
            bar = tqdm(total=len(todo), desc="experiment", unit="trial")
        muted = quiet() if bar is not None else nullcontext()   # a design inside (adapt) shows no bar of its own
        muted.__enter__()
        try:
            for _ in todo:
                rec = self._one_trial()
                if "aborted" in rec:
                    self.aborted = rec["aborted"]
                    warnings.warn(f"trial {rec['trial']} aborted, not stored nor learnt from (the next run repeats"
                                  f" it): {rec['aborted']}", RuntimeWarning, stacklevel=3)
                    break
                if "diverged" in rec:
                    self._tail = rec
                    break
                if "stopped" in rec:
                    self.stopped = rec["stopped"]
                    self.flags.append(rec["stopped"])
                    break
                self.stopped = None
                if "flag" in rec:
                    self.flags.append(rec["flag"])
                self._trials.append(rec)
                if self.store is not None:
                    append_record(self.store, rec)
                if callback is not None:
                    callback(rec["trial"], rec["rms"], self.runtime)
                if bar is not None:
                    bar.update(1)
        finally:
            muted.__exit__(None, None, None)
            if bar is not None:
                bar.close()
        return self.result(trials)

    def result(self, trials: int | None = None) -> TrialResult:
        """The :class:`~ilc_control.TrialResult` of the first ``trials`` trials done (default all)."""
        recs = self._trials if trials is None else self._trials[:trials]
        if self._tail is not None and (trials is None or len(recs) < trials):
            recs = [*recs, self._tail]              # the trial the plant blew up in, RMS infinite
        if not recs:
            why = ("" if self.stopped is None else f" (the delay watch stopped {_flag_text(self.stopped)})") + (
                "" if self.aborted is None else f" (trial 0 was aborted: {self.aborted})")
            raise ValueError(f"result: no trial has completed yet{why}")
        proc = self.process
        flagged = [r["flag"] for r in recs if "flag" in r]
        status = "ok"
        if self.aborted is not None:
            status = "aborted: " + self.aborted
        elif self._tail is not None:
            status = f"diverged: the plant's output was not finite at t = {self._tail['diverged']} of trial {self._tail['trial']}"
        elif self.stopped is not None:
            status = "stopped by the delay watch: " + _flag_text(self.stopped)
        elif flagged:
            status = "delay flagged: " + "; ".join(_flag_text(f) for f in flagged)

        def stack(key: str) -> np.ndarray | None:
            if recs[0][key] is None:
                return None
            return np.array([r[key] for r in recs], dtype=float)[None]      # (1, K, ch, T)

        return TrialResult.from_kernel(
            process=proc, rms=np.array([[r["rms"] for r in recs]]), y=stack("outputs"), u=stack("inputs"),
            s=stack("setpoints") if self.runtime.setpoint is not None else None, multiple=False,
            law=self.runtime.kind, model="causal", uncertainty=f"the plant's own ({self._plant_name})",
            disturbance="the plant's own", kappa=None, seed=self.seed, keep="all", status=status)

    def __repr__(self) -> str:
        return (f"Experiment({self.runtime.kind} law on {self._plant_name}, tau={self.process.tau},"
                f" {len(self._trials)} trial(s) done{', store ' + str(self.store) if self.store else ''})")


def _flag_text(flag: dict[str, Any]) -> str:
    lo, hi = flag["interval"]
    return (f"trial {flag['trial']} at t = {flag['t']}, the plant's delay likely {flag['delay']} ({lo}..{hi}),"
            f" the law's {flag['law_tau']}")
