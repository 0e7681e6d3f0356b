"""ILC loops: the indirect scheme (inner loop + PD set-point law) and the direct law (60).

Both run on the causal delayed plant of ERRATA B2-B3 by default; ``model="delay_free"``
runs the paper's delay-free models (11) / (61) instead, for comparison. The loops ask
their law for everything specific to it (gains, closed loops).
"""

from __future__ import annotations

import numbers
from abc import ABC, abstractmethod
from functools import lru_cache
from typing import Any

import control as ct
import numpy as np

from .._validation import as_int, as_real, as_seed, check_memory, choice
from ..exceptions import DimensionError
from ..laws import MODELS, DirectLaw, IndirectLaw, as_law
from ..model import DISTURBANCE_KINDS, UNCERTAINTY_MODES, BatchProcess, Disturbance, make_disturbance
from .draws import Draws
from .engine import Prepared, block_size, controller_process, default_threads, delays_for, run_blocks, serial_kernels
from .kernel import KEEP
from .perdelay import per_delay_plan
from .results import TrialResult, kept_count

__all__ = ["ILCLoop", "DirectILCLoop"]


@lru_cache(maxsize=32)
def _named_disturbance(kind: str, T: int, nd: int, amplitude: float = 0.0, bound: float = 0.0) -> Disturbance:
    # the named disturbances are the same every run (only read: the kernels and draws never write
    # them); making one was a tenth of a single run's Python time
    d = make_disturbance(kind, samples=T, channels=nd, amplitude=amplitude, bound=bound)
    d.signal.setflags(write=False)
    return d


def _disturbance(process: BatchProcess, disturbance: Any) -> Disturbance:
    T, nd = process.samples, process.n_disturbances
    if disturbance is None:
        return _named_disturbance("none", T, nd)
    if isinstance(disturbance, str):
        choice("disturbance", disturbance, DISTURBANCE_KINDS)
        if disturbance == "none":
            return _named_disturbance("none", T, nd)
        # a named disturbance is the process's own: its level is part of the process, not the paper's
        # 10 sin(t) whatever the process (on a process with reference level 1 that tripled the RMS)
        amplitude, bound = process.disturbance_amplitude, process.disturbance_bound
        if amplitude is None or (disturbance == "nonrepetitive" and bound is None):
            need = "disturbance_amplitude" + (" and disturbance_bound" if disturbance == "nonrepetitive" else "")
            raise ValueError(f"disturbance={disturbance!r}: this process declares no disturbance level; give"
                             f" BatchProcess(..., {need}=...), or pass the signal itself (an array of shape"
                             f" ({nd}, {T}) or a Disturbance)")
        return _named_disturbance(disturbance, T, nd, amplitude, bound or 0.0)
    if isinstance(disturbance, Disturbance):
        d = disturbance
    else:
        d = Disturbance(disturbance, label="custom repetitive")
    if d.signal.shape != (nd, T):
        raise DimensionError(f"disturbance: expected a signal of shape ({nd}, {T}) for this process,"
                             f" got {d.signal.shape}")
    return d


class _Loop(ABC):
    law_name = ""
    _law_type: type = object

    def __init__(self, process: BatchProcess, gains: Any) -> None:
        if not isinstance(process, BatchProcess):
            raise TypeError(f"process: expected a BatchProcess, got {type(process).__name__}")
        self.process = process
        self.law = as_law(gains, self._law_type).check(process)
        # the law in the kernel's form, by model (see _prepared); it holds the process and law it
        # was made from, so their ids cannot be reused while it is kept
        self._kernel_form: dict[tuple, tuple] = {}
        # the set-point maps and fits of learn_per_delay's runs, for this process and law (see _learnt)
        self._per_delay: dict[str, Any] = {}

    @property
    def gains(self) -> Any:
        """The law this loop runs (its earlier name)."""
        return self.law

    def __repr__(self) -> str:
        return f"{type(self).__name__}(process={self.process.name or 'BatchProcess'!r}, tau={self.process.tau})"

    def closed_loop(self, model: str = "causal") -> ct.StateSpace:
        """The nominal loop within one trial as a ``control.StateSpace`` (see the law's ``closed_loop``)."""
        return self.law.closed_loop(self.process, model=model)

    @abstractmethod
    def _prepare(self, delay_free: bool) -> Prepared:
        """The loop's law and process in the kernel's form."""

    def _learnt(self) -> dict[str, dict]:
        # as _prepared: made again if the loop's process or law were replaced (both kept, so no id is reused)
        key = (id(self.process), id(self.law))
        if self._per_delay.get("key") != key:
            self._per_delay = {"key": key, "owners": (self.process, self.law), "maps": {}, "fits": {}}
        return self._per_delay

    def _prepared(self, delay_free: bool) -> Prepared:
        # made once per model; made again if the loop's process, law or options were replaced
        key = (delay_free, id(self.process), id(self.law), getattr(self, "feedback_trial0", None))
        cache = self._kernel_form
        if key not in cache:
            cache.clear()
            cache[key] = (self._prepare(delay_free), self.process, self.law)
        return cache[key][0]

    def run(self, trials: int, *, uncertainty: str = "none", kappa: float | None = None,
            disturbance: Any = None, realisations: int | None = None,
            seed: int | np.random.Generator | None = None, model: str = "causal",
            keep: str = "all", threads: int | None = None, delay: Any = None,
            learn_per_delay: bool = False) -> TrialResult:
        """Run ``trials`` trials (trial 0 is the zero set-point / zero input trial).

        Parameters
        ----------
        trials : int
        uncertainty : {"none", "fixed", "repeated", "fresh"}
            How ``Delta(t) = kappa(t) I`` varies (ERRATA C5); see
            :mod:`ilc_control.model.uncertainty`.
        kappa : float, optional
            The constant kappa for ``uncertainty="fixed"``.
        disturbance : None, {"none", "repetitive", "nonrepetitive"}, array_like or Disturbance
            A name gives the paper's ``10 sin(t)`` (Case 2) or ``10 sin(t) + w_k(t)``,
            ``w`` uniform on [-5, 5] and new every trial (Case 3); an array is a
            repetitive disturbance of shape ``(alpha + 1,)`` or ``(nd, alpha + 1)``.
        realisations : int, optional
            Run M independent realisations of the random parts in one call; every
            array of the result gains a leading axis of length M. Default: one run,
            no extra axis.
        seed : int or numpy.random.Generator, optional
            The same seed gives the same trials, bitwise, whatever ``keep`` is.
        model : {"causal", "delay_free"}
            The implementable loop with a true input delay (default), or the paper's
            delay-free model (11) / (61).
        keep : {"all", "last", "rms"}
            What the result stores besides the RMS of every trial: every trial's signals
            (default), the last trial's only, or none (Monte Carlo at scale: memory then
            grows with ``realisations x trials``, not with the samples). With ``"last"`` or
            ``"rms"`` and ``uncertainty="fresh"`` the kappa drawn is not kept either.
        threads : int, optional
            Threads that run blocks of realisations side by side (default: every core this
            process may use; a run of one block uses one). The numbers do not depend on it.
            Give 1 where processes already share the cores (a process pool, a dask worker).
        delay : int, sequence of int or array_like, optional
            The plant's true input delay, apart from the law's (whose controller is built for
            ``law.tau``): an int (constant), one per trial ``(trials,)``, or one per trial and sample
            ``(trials, alpha + 1)`` (the plant at ``t`` receives the command issued at ``t - d(t)``).
            Default: the process's nominal ``tau``.
        learn_per_delay : bool
            The indirect law's set-point learnt per delay, as ``Experiment(..., learn_per_delay=True)``
            learns it, with each trial's delay the one this run gives it (the experiment names it from
            the trial's records; see :mod:`ilc_control.sim.perdelay`): one delay per trial, or a constant.

        Returns
        -------
        TrialResult
        """
        trials = as_int("trials", trials, minimum=1)
        choice("uncertainty", uncertainty, UNCERTAINTY_MODES)
        choice("model", model, MODELS)
        choice("keep", keep, tuple(KEEP))
        _check_per_delay(learn_per_delay, self.law, model)
        multiple = realisations is not None
        M = 1 if realisations is None else as_int("realisations", realisations, minimum=1)
        seed = as_seed("seed", seed)
        threads = default_threads() if threads is None else as_int("threads", threads, minimum=1)
        block = block_size(M, threads)
        threads = min(threads, -(-M // block))
        proc = self.process
        if uncertainty != "none" and proc.uncertainty is None:
            raise ValueError(f"uncertainty={uncertainty!r}: this process has no uncertainty description")
        kappa = None if kappa is None else as_real("kappa", kappa)
        if kappa is not None and uncertainty != "fixed":
            raise ValueError(f"kappa: only used with uncertainty='fixed', got uncertainty={uncertainty!r}")
        if model == "delay_free" and getattr(self.law, "augmented", False):
            raise ValueError("model='delay_free': this law has the augmented structure, designed on the delayed"
                             " plant; it has no delay-free model")
        dist = _disturbance(proc, disturbance)
        rng = np.random.default_rng(seed)
        fresh = uncertainty == "fresh"
        draws = Draws(proc, dist, mode=uncertainty, kappa=kappa, M=M, trials=trials, rng=rng, block=block,
                      keep_kappa=keep == "all" or not fresh, in_kernel=not serial_kernels(M))
        check_memory(f"run(trials={trials}, realisations={M}, keep={keep!r})",
                     _memory(proc, M, trials, keep, fresh, _drawn(draws, M, block * threads)),
                     "run fewer realisations per call (and combine the RMS of several calls), or keep='rms'")
        prep = self._prepared(model == "delay_free")
        if delay is None and model == "causal" and self.law.design_tau(proc) != proc.tau:
            delay = proc.tau            # a law of another delay than the plant's nominal one
        delays = delays_for(prep, delay, trials, proc.samples)
        plan = None
        if learn_per_delay:
            plan = per_delay_plan(proc, self.law, delays, trials, self._learnt())
        draws.allocate()
        rms, y, u, s = run_blocks(prep, draws, M, trials, keep=keep, threads=threads, delays=delays, plan=plan)
        label = uncertainty if uncertainty != "fixed" else f"fixed (kappa={float(kappa):g})"  # type: ignore[arg-type]
        kap = draws.kappa_kept
        if kap is not None:
            kap.setflags(write=False)
        return TrialResult.from_kernel(
            process=proc, rms=rms, y=y, u=u, s=s, multiple=multiple, keep=keep, law=self.law_name,
            model=model, uncertainty=label, disturbance=dist.label, kappa=kap,
            seed=seed if isinstance(seed, numbers.Integral) else None)


def _check_per_delay(learn: Any, law: Any, model: str) -> None:
    """``run``'s ``learn_per_delay`` refused where it has no meaning, before anything is built."""
    if not isinstance(learn, bool):
        raise TypeError(f"learn_per_delay: expected True or False, got {learn!r}")
    if not learn:
        return
    if not isinstance(law, IndirectLaw):
        raise TypeError("learn_per_delay: expected an indirect law (its set-point is what is learnt per delay;"
                        f" a direct law's feed-forward is rebuilt from each trial), got a {type(law).__name__}")
    if model != "causal" or law.augmented:
        raise ValueError("learn_per_delay: the set-point is learnt per delay of the plant on the loop that runs"
                         " (model='causal', a law of the predictor structure); got"
                         f" model={model!r}{', an augmented law' if law.augmented else ''}")


def _drawn(draws: Draws, M: int, in_flight: int) -> int:
    """Realisations whose draws are held at once: none when the kernel draws, the ``in_flight``
    realisations of the blocks drawn and running when streamed, else all."""
    if draws.in_kernel:
        return 0
    return min(M, in_flight) if draws.streamed else M


def _memory(proc: BatchProcess, M: int, trials: int, keep: str, fresh: bool, drawn: int) -> float:
    """Bytes a run holds at its peak: the signals kept (and the errors made from them on access),
    the draws of ``drawn`` realisations, the kappa kept."""
    p, m, nd, T = proc.n_outputs, proc.n_inputs, proc.n_disturbances, proc.samples
    kept = kept_count(keep, trials)
    kappa_kept = M * T * (trials if fresh else 1) if keep == "all" or not fresh else 0
    return 8.0 * (M * kept * T * (3 * p + m) + drawn * trials * T * (nd + (1 if fresh else 0))
                  + kappa_kept + 2 * M * trials)


class ILCLoop(_Loop):
    """The indirect scheme of Fig. 1: observer + predictor + inner law (K1, K2), PD set-point law (K3, K4).

    Inner law (causal form of (9), ERRATA B2):
    ``u(t) = K1 (y_r(t + tau) - C x_p(t)) + K2 x_p(t)``; outer law (23):
    ``y_r,k+1(t) = y_r,k(t) + K3 e_k(t) + K4 (e_k(t+1) - e_k(t))``, ``y_r,0 = 0``.

    Parameters
    ----------
    process : BatchProcess
    gains : IndirectLaw, or a design result carrying one

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> res = ilc.ILCLoop(proc, ilc.cases.paper_gains(1, "indirect")).run(trials=5)
    >>> res.rms.shape, res.trials_to(1e-3, relative=True)
    ((5,), 3)
    """

    law_name = "indirect"
    _law_type = IndirectLaw

    def _prepare(self, delay_free):
        return Prepared(controller_process(self.process, self.law, "ILCLoop"), self.law,
                        delay_free=delay_free)


class DirectILCLoop(_Loop):
    """The direct-type law (60) on the causal delayed plant (see :class:`ilc_control.DirectLaw`).

    Trial 0 is the paper's ``u_0 = 0``: the *open-loop* uncertain plant, which for kappa = +0.5
    has a pole at 1.15 and, driven by the disturbance ``10 sin(t)``, an RMS above 1e10. With
    ``feedback_trial0=True`` trial 0 runs the law's feedback term ``u_0 = Kd1 x_p`` instead.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> res = ilc.DirectILCLoop(proc, ilc.cases.paper_gains(1, "direct")).run(trials=8)
    >>> res.trials_to(1e-3, relative=True)
    6
    """

    law_name = "direct"
    _law_type = DirectLaw

    def __init__(self, process: BatchProcess, gains: Any, *, feedback_trial0: bool = False) -> None:
        super().__init__(process, gains)
        if not isinstance(feedback_trial0, bool):
            raise TypeError(f"feedback_trial0: expected True or False, got {feedback_trial0!r}")
        self.feedback_trial0 = feedback_trial0

    def _prepare(self, delay_free):
        return Prepared(controller_process(self.process, self.law, "DirectILCLoop"), self.law,
                        delay_free=delay_free, feedback_trial0=self.feedback_trial0)
