"""A simulated plant whose input delay changes from trial to trial: a machine whose dead time moves
between cycles, to try a law on before the machine (``Experiment(..., contains_delay=True)``)."""

from __future__ import annotations

from collections import deque
from typing import Any

import control as ct
import numpy as np

from .plants import _LinearPlant, value_digest

__all__ = ["TrialDelayPlant", "plant_with_trial_delays"]


class TrialDelayPlant:
    """A discrete plant behind a register of ``delays[k]`` samples in trial ``k`` (see
    :func:`plant_with_trial_delays`)."""

    def __init__(self, plant: Any, delays: Any, first_trial: int = 0) -> None:
        if not isinstance(plant, ct.StateSpace) or not plant.isdtime(strict=True):
            raise ValueError(f"plant: expected a discrete control.StateSpace (its own sample time), got"
                             f" {type(plant).__name__}{'' if not isinstance(plant, ct.StateSpace) else ' in continuous time'}")
        seq = np.asarray(delays)
        if seq.ndim != 1 or seq.size == 0 or seq.dtype.kind not in "iu":
            raise TypeError(f"delays: expected a sequence of integers, one per trial, got {delays!r:.80}")
        if np.any(seq < 0):
            raise ValueError(f"delays: expected delays of at least 0 samples, got {seq.min()}")
        if not isinstance(first_trial, (int, np.integer)) or not 0 <= first_trial < seq.size:
            raise ValueError(f"first_trial: expected a trial in 0..{seq.size - 1}, got {first_trial!r}")
        self._plant = _LinearPlant(plant, None)     # strictly proper, checked there
        self.delays = tuple(int(d) for d in seq)
        self.ninputs, self.noutputs = self._plant.ninputs, self._plant.noutputs
        #: the trial running (the last ``reset()``); ``first_trial - 1`` before the first
        self.trial = int(first_trial) - 1
        self._register: deque = deque()

    def fingerprint(self) -> str:
        # the plant and its delays; not where it starts, so a rebuilt plant resumes the same store
        return f"{self._plant.fingerprint()}, delays {value_digest(list(self.delays))[0]}"

    def reset(self) -> np.ndarray:
        """The next trial: its delay's register empty (zero commands), the plant at rest."""
        if self.trial + 1 >= len(self.delays):
            raise ValueError(f"plant: its delays are given for {len(self.delays)} trials; trial {self.trial + 1}"
                             " was begun")
        self.trial += 1
        self._register = deque([np.zeros(self.ninputs)] * self.delays[self.trial])
        return self._plant.reset()

    def step(self, u: Any) -> np.ndarray:
        """The command ``u`` issued now enters the register; the one issued ``delays[k]`` samples ago acts."""
        self._register.append(np.asarray(u, dtype=float).reshape(self.ninputs))
        return self._plant.step(self._register.popleft())


def plant_with_trial_delays(plant: Any, delays: Any, *, first_trial: int = 0) -> TrialDelayPlant:
    """A plant for :class:`~ilc_control.Experiment` (``contains_delay=True``) whose input delay is
    ``delays[k]`` samples in trial ``k``: each ``reset()`` starts the next trial.

    Parameters
    ----------
    plant : control.StateSpace
        Discrete and strictly proper, without the delay (``process.plant``).
    delays : sequence of int
        One delay per trial, at least 0.
    first_trial : int
        The trial the next ``reset()`` begins: a plant rebuilt to resume a stored experiment whose first
        ``first_trial`` trials are done (its fingerprint is the same).

    Examples
    --------
    >>> import dataclasses, ilc_control as ilc
    >>> proc = dataclasses.replace(ilc.cases.injection_molding(tau=4), tau_range=(3, 6))
    >>> plant = ilc.plant_with_trial_delays(proc.plant, [4, 6, 3])
    >>> plant.reset().tolist(), plant.trial
    ([0.0], 0)
    """
    return TrialDelayPlant(plant, delays, first_trial)
