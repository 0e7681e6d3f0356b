"""What the kernels need to learn the set-point per delay: each delay's map, the fit of each set of delays
seen, and for each trial the delay it ran, its weight in that delay's mean and the fit that follows.

The rule is the experiment's (:mod:`ilc_control.deploy.per_delay`) with each trial's delay known, as the
simulation knows it: the experiment's own naming named every trial right on the noise-free case study
(``benchmarks/RESULTS.md``), and the certificate (:func:`~ilc_control.certify_per_delay`) takes it so.
Trial 0 is not learnt from (its set-point is zero, so its records tell no delay apart in the experiment
either): after it, the law's own update. A delay that changes within a trial has no delay per trial: refused.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

__all__ = ["PerDelayPlan", "no_plan", "per_delay_plan"]


class PerDelayPlan(NamedTuple):
    """The kernels' arguments, in their order (after ``delays``)."""

    G: np.ndarray           # (slots, T p, T p): each delay's set-point map, slots in increasing delay
    F: np.ndarray           # (fits, T p, slots T p): the least-squares fit of each seen set's means
    slot: np.ndarray        # (K,): the slot of trial k's delay; -1: not learnt from (the law's own update)
    weight: np.ndarray      # (K,): 1 / (trials of that delay up to k, trial 0 not counted)
    fit: np.ndarray         # (K,): the fit of the delays seen up to trial k

    @property
    def slots(self) -> int:
        return int(self.G.shape[0])


def no_plan(trials: int) -> PerDelayPlan:
    """A run without per-delay learning: no trial is learnt from per delay."""
    z = np.zeros((1, 1, 1))
    return PerDelayPlan(z, z, np.full(trials, -1, dtype=np.int64), np.zeros(trials), np.zeros(trials, dtype=np.int64))


def per_delay_plan(process: Any, law: Any, delays: np.ndarray, trials: int,
                   cache: dict[str, dict] | None = None) -> PerDelayPlan:
    """The plan for a run of ``trials`` trials on the kernel's ``delays`` ``(K or 1, T or 1)``; ``cache``
    (``{"maps": {}, "fits": {}}``, kept by the loop for its process and law) keeps each delay's map and each
    seen set's least squares for the next run: they were most of a run's time (80 ms of 81)."""
    from ..laws.phases import setpoint_map

    cache = {"maps": {}, "fits": {}} if cache is None else cache

    if delays.shape[1] != 1:
        raise ValueError("learn_per_delay: a delay that changes within the trial (a (trials, samples) array) has no"
                         " delay per trial to learn for; give one delay per trial")
    seq = [int(delays[min(k, delays.shape[0] - 1), 0]) for k in range(trials)]
    learnt = sorted(set(seq[1:]))           # trial 0 is not learnt from
    if not learnt:
        return no_plan(trials)
    p = process.n_outputs
    for d in learnt:
        if d not in cache["maps"]:
            cache["maps"][d] = setpoint_map(process, law, d)
    G = np.stack([cache["maps"][d] for d in learnt])
    Tp = G.shape[1]
    slot_of = {d: i for i, d in enumerate(learnt)}
    slot, weight, fit = np.full(trials, -1, dtype=np.int64), np.zeros(trials), np.zeros(trials, dtype=np.int64)
    counts: dict[int, int] = {}
    fits: list[np.ndarray] = []
    seen: tuple[int, ...] = ()
    for k in range(1, trials):
        d = seq[k]
        counts[d] = counts.get(d, 0) + 1
        slot[k], weight[k] = slot_of[d], 1.0 / counts[d]
        if d not in seen:
            seen = tuple(sorted((*seen, d)))
            if seen not in cache["fits"]:
                A = np.vstack([cache["maps"][x][p:] for x in seen])
                cache["fits"][seen] = np.linalg.pinv(A, rcond=np.finfo(float).eps * max(A.shape))
            fits.append(_placed(cache["fits"][seen], [slot_of[x] for x in seen], G.shape[0], p, Tp))
        fit[k] = len(fits) - 1
    return PerDelayPlan(G, np.stack(fits), slot, weight, fit)


def _placed(pinv: np.ndarray, slots: list[int], n_slots: int, p: int, Tp: int) -> np.ndarray:
    """``F``: the least squares over ``t = 1..alpha`` of a seen set's stacked maps (``pinv``, the cut-off of
    :func:`numpy.linalg.lstsq` with ``rcond=None``, the experiment's), on every slot's mean."""
    F = np.zeros((Tp, n_slots * Tp))
    for j, s in enumerate(slots):
        F[:, s * Tp + p:(s + 1) * Tp] = pinv[:, j * (Tp - p):(j + 1) * (Tp - p)]
    return F
