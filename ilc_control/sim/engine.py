"""Running the trial kernel: model arrays in the kernel's form, realisations in blocks, results out."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from typing import Any

import numpy as np

from .forms import DirectForm, IndirectForm, kernels_of, work_of
from .kernel import BLOCK, KEEP
from .results import kept_count
from .pcg import no_draws
from .perdelay import no_plan
from .serial import SERIAL_BELOW

__all__ = ["simulate_indirect", "simulate_direct", "predictor_matrices", "Prepared", "run_blocks", "serial_kernels",
           "default_threads", "require_one_delay", "controller_process", "delays_for",
           "block_size"]


_NOTHING_KEPT = np.empty((0, 1, 1))
#: fewest realisations a thread of a run is given
PER_THREAD = 32


def serial_kernels(M: int) -> bool:
    """Whether a run of M realisations runs on the serial kernels (which read their draws from
    arrays) rather than the block kernels (which may draw themselves): the one place that decides."""
    return M < SERIAL_BELOW


def default_threads() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:      # not on Linux
        return max(1, os.cpu_count() or 1)


def block_size(M: int, threads: int) -> int:
    """Realisations per kernel call: at most BLOCK, and small enough that every thread gets one;
    a thread is only worth its start below PER_THREAD realisations (measured: 32 on 2 threads
    break even, 10 lose 10 %)."""
    threads = min(threads, max(1, M // PER_THREAD))
    if threads <= 1:
        return BLOCK
    return min(BLOCK, -(-M // threads))


def _draw_and_call(call: Callable[..., None], i0: int, draw: Callable[[], tuple]) -> None:
    call(i0, *draw())


def _each(call: Callable[..., None], blocks: Iterable[Any], threads: int) -> None:
    # `blocks` yields (i0, draw): draw() gives the block's arrays, on the thread that runs it.
    # The blocks write disjoint realisation ranges of the outputs, so they may run in any order;
    # at most `threads` are submitted at once, so only as many blocks of draws are alive.
    if threads <= 1:
        for i0, draw in blocks:
            _draw_and_call(call, i0, draw)
        return
    with ThreadPoolExecutor(threads, thread_name_prefix="ilc-kernel") as pool:
        running: set = set()
        for i0, draw in blocks:
            if len(running) >= threads:
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for job in done:
                    job.result()
            running.add(pool.submit(_draw_and_call, call, i0, draw))
        for job in running:
            job.result()


def require_one_delay(law: Any, process: Any, what: str) -> None:
    """Refuse a law designed for another delay than the process's nominal one, where ``what`` runs
    the plant and the controller with one delay."""
    tau = getattr(law, "tau", None)
    if tau is not None and tau != process.tau:
        from ..exceptions import DelayMismatchError

        raise DelayMismatchError(
            f"{what} runs the plant with the law's own delay; this law was designed for tau = {tau}, the process's"
            f" nominal delay is {process.tau}. To see the law on a plant of another delay, run"
            " ilc.Experiment(law, process, plant, contains_delay=True) with a plant of that delay"
            " (ilc.add_input_delay(plant, d)), or judge it with ilc.certify / ilc.delay_margin; to use the gains at the process's delay, law.with_tau("
            f"{process.tau})")


def controller_process(process: Any, law: Any, what: str) -> Any:
    """The process as the law's controller models it: with the delay the law was designed for.

    A law designed for a delay outside ``process.tau_interval`` is refused: its plant is not one
    the process says it may be."""
    tau = law.design_tau(process)
    lo, hi = process.tau_interval
    if not lo <= tau <= hi:
        from ..exceptions import DelayMismatchError

        raise DelayMismatchError(f"{what}: the law was designed for tau = {tau}, outside the delays this process"
                                 f" may have ({lo}..{hi}, tau_range); design the law for a delay in the range,"
                                 " or widen the process's tau_range if the plant may have that delay")
    if tau == process.tau:
        return process
    import dataclasses

    return dataclasses.replace(process, tau=tau, tau_range=None)


def predictor_matrices(A: np.ndarray, B: np.ndarray, tau: int) -> tuple[np.ndarray, np.ndarray]:
    """``A^tau`` and ``Phi[j] = A^(tau-1-j) B`` for the tau-step predictor."""
    n, m = B.shape
    Phi = np.zeros((tau, n, m))
    power = np.eye(n)
    for j in range(tau - 1, -1, -1):
        Phi[j] = power @ B
        power = power @ A
    return power, Phi


def _c(a):
    # Writable C-ordered float64 arrays (copied only when needed): the model arrays are read-only,
    # and numba compiles (and caches) a separate specialisation for every array flavour.
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


def _plant(process):
    A, B, C, Bd = _c(process.A), _c(process.B), _c(process.C), _c(process.Bd)
    n, m = B.shape
    if process.uncertainty is None:
        dA1, dB1 = np.zeros((n, n)), np.zeros((n, m))
    else:
        dA1, dB1 = _c(process.uncertainty.dA_unit), _c(process.uncertainty.dB_unit)
    return A, B, C, Bd, dA1, dB1


def _signals(M, trials, keep, channels, T):
    kept = kept_count(keep, trials)
    # every entry kept is written by the kernel (NaN after an overflow): no fill pass
    return [np.empty((kept, ch, T, M)) for ch in channels]


class Prepared:
    """One law on one process in the kernel's form (:attr:`form`, an :class:`~.forms.IndirectForm` or
    :class:`~.forms.DirectForm`): every array that does not change from run to run (the model's arrays
    are read-only, so the kernels get writable C-ordered copies), made once per loop
    (:class:`ilc_control.ILCLoop` keeps it). :attr:`kind` is ``"indirect"`` or ``"direct"``, for messages
    and the work arrays; what runs is chosen by the form's type."""

    def __init__(self, process: Any, law: Any, *, delay_free: bool = False, feedback_trial0: bool = False) -> None:
        from ..laws import IndirectLaw

        # the kernels run the plant and the law's controller with one delay: the law's
        require_one_delay(law, process, "the compiled kernel")
        indirect = isinstance(law, IndirectLaw)
        augmented = indirect and law.augmented
        lead = process.tau if not delay_free else 0
        if augmented:
            process = process.augmented()
        A, B, C, Bd, dA1, dB1 = _plant(process)
        r = _c(process.reference_2d)
        self.p, self.T = r.shape
        self.n, self.m = B.shape
        self.nd = Bd.shape[1]
        self.kind = "indirect" if indirect else "direct"
        self.form: IndirectForm | DirectForm
        self.channels: tuple[int, ...]
        tau = 0 if delay_free or augmented else process.tau
        Atau, Phi = predictor_matrices(A, B, tau)
        #: the plant's delay in the kernel's frame, per trial and sample (K or 1, T or 1): the law's own
        #: unless a run says otherwise (delays_for)
        self.delays = np.full((1, 1), tau, dtype=np.int64)
        self.own_delay = tau
        self.structure_fixed = bool(delay_free or augmented)
        if indirect:
            L, K1, K2 = _c(law.L), _c(law.K1), _c(law.K2)
            self.form = IndirectForm(A=A, B=B, C=C, Bd=Bd, dA1=dA1, dB1=dB1, L=L, K1=K1, K2=K2, G=_c(K2 - K1 @ C),
                                     K3=_c(law.K3), K4=_c(law.K4), elead=int(law.error_lead),
                                     qpole=float(law.filter_pole), Atau=Atau, Phi=Phi, AtL=Atau @ L,
                                     measured=bool(delay_free or augmented), lead=lead,
                                     start=-lead if augmented else 0, r=r)
            self.channels = (self.p, self.m, self.p)
        else:
            Ld = _c(law.Ld)
            self.form = DirectForm(A=A, B=B, C=C, Bd=Bd, dA1=dA1, dB1=dB1, Ld=Ld, Kd1=_c(law.Kd1), Kd2=_c(law.Kd2),
                                   Kd3=_c(law.Kd3), elead=int(law.error_lead), qpole=float(law.filter_pole),
                                   Atau=Atau, Phi=Phi, AtL=Atau @ Ld,
                                   feedback0=bool(feedback_trial0), r=r)
            self.channels = (self.p, self.m)


def delays_for(prep: Prepared, delay: Any, trials: int, samples: int) -> np.ndarray:
    """The plant's true delay for a run of ``prep``: an int (constant), one per trial ``(trials,)``, or
    one per trial and sample ``(trials, samples)``, as the kernels' ``(K or 1, T or 1)`` int64 array.
    None: the law's own delay."""
    from ..exceptions import DelayMismatchError

    if delay is None:
        return prep.delays
    if prep.structure_fixed:
        raise DelayMismatchError("delay: this run has no input register apart from the plant (the paper's"
                                 " delay-free model, or a law of the augmented structure, whose kernel holds the"
                                 " register in the plant's state); run it with Experiment on a delayed plant")
    arr = np.asarray(delay)
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
        if not (np.issubdtype(arr.dtype, np.floating) and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr))):
            raise TypeError(f"delay: expected whole numbers of samples, got {delay!r}")
    arr = arr.astype(np.int64)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if arr.shape[0] != trials:
            raise ValueError(f"delay: expected one delay per trial ({trials}), got {arr.shape[0]}")
        arr = arr.reshape(-1, 1)
    elif arr.ndim != 2 or arr.shape != (trials, samples):
        raise ValueError(f"delay: expected an int, {trials} delays (one per trial) or a ({trials}, {samples})"
                         f" array (one per trial and sample), got shape {arr.shape}")
    if np.any(arr < 0) or np.any(arr > samples - 1):
        raise ValueError(f"delay: expected delays from 0 to the trial length {samples - 1}, got"
                         f" {int(arr.min())}..{int(arr.max())}")
    return np.ascontiguousarray(arr)


def run_blocks(prep: Prepared, blocks: Any, M: int, trials: int, *, keep: str = "all", threads: int = 1,
               delays: np.ndarray | None = None, plan: Any = None) -> tuple:
    """Run M realisations of ``prep``, ``blocks`` yielding ``(i0, draw)`` for consecutive blocks of them
    (``draw()`` returns the block's ``(kappa, dist, gen, genf)``, see :mod:`ilc_control.sim.draws`),
    on up to ``threads`` threads (the kernels release the GIL; the numbers do not depend on it).

    ``plan``: the indirect law's set-point learnt per delay (:func:`~ilc_control.sim.perdelay.per_delay_plan`;
    default none).

    Returns ``(rms (M, K), outputs, inputs, setpoints or None)``, the signals ``(M, K kept, ch, T)``
    (views of realisation-innermost arrays) or None when ``keep="rms"``.
    """
    code = KEEP[keep]
    form, T = prep.form, prep.T
    dl = prep.delays if delays is None else delays
    dims = (prep.n, prep.m, prep.p)
    rms = np.empty((M, trials))
    signals = _signals(M, trials, keep, prep.channels, T)
    serial = serial_kernels(M)
    kappa_out = getattr(blocks, "kappa_out", _NOTHING_KEPT)
    block = getattr(blocks, "block", BLOCK)
    kernel = kernels_of(form)[0 if serial else 1]
    work = work_of(form)[0 if serial else 1]

    indirect = prep.kind == "indirect"
    if plan is None:
        plan = no_plan(trials)
    elif not indirect:
        raise ValueError("learn_per_delay: expected an indirect law (its set-point is what is learnt per delay)")
    Tp = plan.G.shape[1]

    def learning(rows: int | None) -> tuple:
        # the indirect kernels' per-delay arguments, with their work arrays (each delay's mean, a scratch)
        if not indirect:
            return ()
        shape = (plan.slots, Tp) if rows is None else (plan.slots, Tp, rows)
        return (*plan, np.zeros(shape), np.zeros(shape[1:]))

    def call(i0, kappa, dist, gen, genf):
        if serial:
            kernel(*form, dl, *learning(None), _c(kappa), _c(dist), trials, code, i0, *signals, rms, work(*dims, T))
            return
        # a block's realisations: those of its arrays, or when the kernel draws, a whole block
        # (the last one: what is left)
        rows = min(block, M - i0) if gen[0] or gen[1] else max(kappa.shape[0], dist.shape[0])
        kernel(*form, dl, *learning(rows), _c(kappa), _c(dist), gen, genf, kappa_out, trials, code, i0, *signals,
               rms, work(*dims, prep.nd, T, rows))

    _each(call, blocks, threads)
    if code == 0:
        return rms, None, None, None
    view = [a.transpose(3, 0, 1, 2) for a in signals]     # (M, K kept, ch, T) views
    return (rms, *view) if len(view) == 3 else (rms, *view, None)     # the direct law keeps no set-points


def _one_block(kappa, dist):
    return [(0, lambda: (kappa, dist, *no_draws()))], max(kappa.shape[0], dist.shape[0])


def simulate_indirect(process: Any, gains: Any, kappa: np.ndarray, dist: np.ndarray, trials: int, *,
                      delay_free: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run the indirect scheme; returns ``(outputs, inputs, setpoints)``, each ``(M, K, ch, T)``.

    ``delay_free=True`` runs the paper's model (11): no delay, K1 on the measured output. A law
    with the augmented structure runs on the delayed plant written as a plant without delay
    (its state holds the input register), K1 on the measured output, commands issued from
    ``t = -tau`` and reading ``y_r(t + tau)``.
    """
    blocks, M = _one_block(kappa, dist)
    _, y, u, s = run_blocks(Prepared(process, gains, delay_free=delay_free), blocks, M, trials)
    return y, u, s


def simulate_direct(process: Any, gains: Any, kappa: np.ndarray, dist: np.ndarray, trials: int, *,
                    delay_free: bool = False, feedback_trial0: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Run the direct-type law (60); returns ``(outputs, inputs)``, each ``(M, K, ch, T)``.

    ``feedback_trial0``: trial 0 runs ``u_0 = Kd1 x_p`` instead of the open loop ``u_0 = 0``.
    """
    blocks, M = _one_block(kappa, dist)
    prep = Prepared(process, gains, delay_free=delay_free, feedback_trial0=feedback_trial0)
    _, y, u, _ = run_blocks(prep, blocks, M, trials)
    return y, u
