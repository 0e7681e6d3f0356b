"""The random parts of a run (kappa(t), the non-repetitive disturbance), drawn block by block.

A Monte-Carlo run of 10000 realisations x 30 trials x 201 samples with fresh kappa would hold
482 MB of kappa alone; the kernel needs one block of realisations at a time. The blocks are
drawn so that the numbers are *bitwise* those of drawing everything at once (all of kappa, then
all of the disturbance, from the one generator): numpy fills arrays in C order, one 64-bit draw
per double, so consecutive blocks of realisations are consecutive pieces of the one stream; the
disturbance comes from a copy of the generator advanced past every kappa draw. That needs a
generator that can jump ahead by a number of draws (PCG64, numpy's default, and PCG64DXSM);
any other bit generator draws everything at once, as before.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

__all__ = ["Draws"]

# advance(delta) means "as if delta 64-bit draws had occurred" for these bit generators only
# (Philox's advance counts blocks of four).
_JUMPABLE = (np.random.PCG64, np.random.PCG64DXSM)


class Draws:
    """kappa and disturbance for M realisations, served in blocks of ``block`` realisations.

    ``kappa_kept`` is the whole kappa realisation when ``keep_kappa`` (filled as blocks are
    drawn), else None.
    """

    def __init__(self, process: Any, dist: Any, *, mode: str, kappa: float | None, M: int, trials: int,
                 rng: np.random.Generator, block: int, keep_kappa: bool) -> None:
        self.process, self.dist, self.mode, self.kappa = process, dist, mode, kappa
        self.M, self.trials, self.block, self.rng = M, trials, block, rng
        T = process.samples
        self.depth = trials if mode == "fresh" else 1
        random_kappa = process.uncertainty is not None and mode in ("repeated", "fresh")
        self.kappa_draws = M * self.depth * T if random_kappa else 0
        self.kappa_kept = np.empty((M, self.depth, T)) if keep_kappa else None
        self.streamed = M > block and isinstance(rng.bit_generator, _JUMPABLE)

    def _kappa(self, m: int, rng: np.random.Generator) -> np.ndarray:
        proc = self.process
        if proc.uncertainty is None:
            return np.zeros((m, 1, proc.samples))
        return proc.uncertainty.realise(self.mode, trials=self.trials, samples=proc.samples, realisations=m,
                                        kappa=self.kappa, rng=rng)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        if not self.streamed:
            kap = self._kappa(self.M, self.rng)
            d = self.dist.realise(trials=self.trials, realisations=self.M, rng=self.rng)
            if self.kappa_kept is not None:
                self.kappa_kept[...] = kap
            for i0 in range(0, self.M, self.block):
                i1 = min(i0 + self.block, self.M)
                yield i0, kap[i0:i1], d[i0:i1] if d.shape[0] > 1 else d
            return
        rng_d = self.rng
        if self.kappa_draws and not self.dist.repetitive:
            bg = self.rng.bit_generator
            copy: Any = type(bg)()
            copy.state = bg.state
            copy.advance(self.kappa_draws)
            rng_d = np.random.Generator(copy)
        for i0 in range(0, self.M, self.block):
            i1 = min(i0 + self.block, self.M)
            kap = self._kappa(i1 - i0, self.rng)
            if self.kappa_kept is not None:
                self.kappa_kept[i0:i1] = kap
            yield i0, kap, self.dist.realise(trials=self.trials, realisations=i1 - i0, rng=rng_d)
        if rng_d is not self.rng:
            # leave the caller's generator where drawing everything at once would have left it
            self.rng.bit_generator.state = rng_d.bit_generator.state
