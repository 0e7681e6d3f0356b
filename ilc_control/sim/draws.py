"""The random parts of a run (kappa(t), the non-repetitive disturbance), drawn block by block.

A Monte-Carlo run of 10000 realisations x 30 trials x 201 samples with fresh kappa would hold
482 MB of kappa alone; the kernel needs one block of realisations at a time. The blocks are
drawn so that the numbers are *bitwise* those of drawing everything at once (all of kappa, then
all of the disturbance, from the one generator): numpy fills arrays in C order, one 64-bit draw
per double, so consecutive blocks of realisations are consecutive pieces of the one stream; the
disturbance comes after every kappa draw. Each block draws from a copy of the generator advanced
to its place in that stream, so blocks are drawn independently (on the threads that run them). That needs a
generator that can jump ahead by a number of draws (PCG64, numpy's default, and PCG64DXSM);
any other bit generator draws everything at once, as before.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from functools import partial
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

    def __iter__(self) -> Iterator[tuple[int, Callable[[], tuple[np.ndarray, np.ndarray]]]]:
        """``(i0, draw)`` per block: ``draw()`` returns the block's ``(kappa, dist)``.

        When streamed, every block draws from its own copy of the generator advanced to the
        block's place in the one stream, so blocks may be drawn in any order, on any thread
        (numpy releases the GIL while it fills an array)."""
        if not self.streamed:
            kap = self._kappa(self.M, self.rng)
            d = self.dist.realise(trials=self.trials, realisations=self.M, rng=self.rng)
            if self.kappa_kept is not None:
                self.kappa_kept[...] = kap
            for i0 in range(0, self.M, self.block):
                i1 = min(i0 + self.block, self.M)
                yield i0, _ready(kap[i0:i1], d[i0:i1] if d.shape[0] > 1 else d)
            return
        T, nd = self.process.samples, self.dist.channels
        # the blocks jump from where the stream starts: the caller's generator moves on below,
        # possibly while blocks are still being drawn
        self._start = self.rng.bit_generator.state
        per_kappa = self.kappa_draws // self.M
        per_dist = 0 if self.dist.repetitive else self.trials * nd * T
        for i0 in range(0, self.M, self.block):
            i1 = min(i0 + self.block, self.M)
            yield i0, partial(self._draw_block, i0, i1, per_kappa, per_dist)
        # leave the caller's generator where drawing everything at once would have left it
        bg: Any = self.rng.bit_generator
        bg.advance(self.kappa_draws + self.M * per_dist)

    def _jumped(self, draws: int) -> np.random.Generator:
        copy: Any = type(self.rng.bit_generator)()
        copy.state = self._start
        copy.advance(draws)
        return np.random.Generator(copy)

    def _draw_block(self, i0: int, i1: int, per_kappa: int, per_dist: int) -> tuple[np.ndarray, np.ndarray]:
        kap = self._kappa(i1 - i0, self._jumped(i0 * per_kappa))
        if self.kappa_kept is not None:
            self.kappa_kept[i0:i1] = kap
        d = self.dist.realise(trials=self.trials, realisations=i1 - i0,
                              rng=self._jumped(self.kappa_draws + i0 * per_dist))
        return kap, d


def _ready(kap: np.ndarray, d: np.ndarray) -> Callable[[], tuple[np.ndarray, np.ndarray]]:
    return lambda: (kap, d)
