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

With numpy's default generator (PCG64) and a run on the block kernels, nothing is drawn here at
all: each block gets a *draw spec* (its first realisation's generator states, the jump from one
realisation to the next) and the kernel draws every trial's numbers as it needs them, bitwise
the same (:mod:`ilc_control.sim.pcg`). A block's draw is then ``(kappa, dist, gen, genf)`` with
kappa / dist the arrays the kernel reads for what it does not draw.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from functools import partial
from typing import Any

import numpy as np

from .pcg import KAPPA_DRAWN_ONCE, KAPPA_DRAWN_PER_TRIAL, no_draws, spec

__all__ = ["Draws"]

# advance(delta) means "as if delta 64-bit draws had occurred" for these bit generators only
# (Philox's advance counts blocks of four).
_JUMPABLE = (np.random.PCG64, np.random.PCG64DXSM)


class Draws:
    """kappa and disturbance for M realisations, served in blocks of ``block`` realisations.

    ``kappa_kept`` is the whole kappa realisation when ``keep_kappa`` (filled as blocks are
    drawn), else None. ``in_kernel``: the kernel may draw (it runs blocks of realisations), and
    will when the generator is PCG64 and something is random.
    """

    def __init__(self, process: Any, dist: Any, *, mode: str, kappa: float | None, M: int, trials: int,
                 rng: np.random.Generator, block: int, keep_kappa: bool, in_kernel: bool = False) -> None:
        self.process, self.dist, self.mode, self.kappa = process, dist, mode, kappa
        self.M, self.trials, self.block, self.rng = M, trials, block, rng
        T = process.samples
        self.depth = trials if mode == "fresh" else 1
        random_kappa = process.uncertainty is not None and mode in ("repeated", "fresh")
        self.kappa_draws = M * self.depth * T if random_kappa else 0
        # allocated by allocate(), after the caller's memory check: at realisations=10**8 this array
        # alone is 150 GiB, and numpy's MemoryError would come before the package's TooLargeError
        self.keep_kappa = keep_kappa
        self.kappa_kept: np.ndarray | None = None
        self.streamed = M > block and isinstance(rng.bit_generator, _JUMPABLE)
        random = self.kappa_draws > 0 or not dist.repetitive
        # exactly PCG64: pcg reproduces its stream (a subclass could change it; DXSM is another generator)
        self.in_kernel = in_kernel and random and type(rng.bit_generator) is np.random.PCG64
        self.kappa_out = np.empty((0, 1, 1))

    def allocate(self) -> "Draws":
        """Allocate the kept kappa realisation (once the request's memory has been checked)."""
        if self.keep_kappa and self.kappa_kept is None:
            self.kappa_kept = np.empty((self.M, self.depth, self.process.samples))
            self.kappa_out = self.kappa_kept
        return self

    def _kappa(self, m: int, rng: np.random.Generator) -> np.ndarray:
        proc = self.process
        if proc.uncertainty is None:
            return np.zeros((m, 1, proc.samples))
        return proc.uncertainty.realise(self.mode, trials=self.trials, samples=proc.samples, realisations=m,
                                        kappa=self.kappa, rng=rng)

    def __iter__(self) -> Iterator[tuple[int, Callable[[], tuple]]]:
        """``(i0, draw)`` per block: ``draw()`` returns the block's ``(kappa, dist, gen, genf)``.

        When streamed, every block draws from its own copy of the generator advanced to the
        block's place in the one stream, so blocks may be drawn in any order, on any thread
        (numpy releases the GIL while it fills an array)."""
        if self.in_kernel:
            yield from self._specs()
            return
        if not self.streamed:
            kap = self._kappa(self.M, self.rng)
            d = self.dist.realise(trials=self.trials, realisations=self.M, rng=self.rng)
            if self.kappa_kept is not None:
                self.kappa_kept[...] = kap
            for i0 in range(0, self.M, self.block):
                i1 = min(i0 + self.block, self.M)
                yield i0, _ready(kap[i0:i1], d[i0:i1] if d.shape[0] > 1 else d, *no_draws())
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
        _advance(self.rng, self.kappa_draws + self.M * per_dist)

    def _specs(self) -> Iterator[tuple[int, Callable[[], tuple]]]:
        st = self.rng.bit_generator.state["state"]
        proc, T, nd = self.process, self.process.samples, self.dist.channels
        per_kappa = self.kappa_draws // self.M
        per_dist = 0 if self.dist.repetitive else self.trials * nd * T
        kmode = 0 if not per_kappa else KAPPA_DRAWN_ONCE if self.depth == 1 else KAPPA_DRAWN_PER_TRIAL
        # what the kernel reads for what it does not draw: kappa when not random; the repetitive
        # part of the disturbance (the random part is added to it in the kernel)
        kap = self._kappa(1, self.rng) if not per_kappa else np.zeros((1, 1, T))
        if not per_kappa and self.kappa_kept is not None:
            self.kappa_kept[...] = kap
        d = np.ascontiguousarray(self.dist.signal[None, None, :, :], dtype=np.float64)
        r = proc.uncertainty.radius if per_kappa else 0.0
        b = self.dist.bound if per_dist else 0.0
        for i0 in range(0, self.M, self.block):
            gen, genf = spec(st["state"], st["inc"], kappa_mode=kmode, kappa_offset=i0 * per_kappa,
                             kappa_stride=per_kappa, dist_drawn=per_dist > 0,
                             dist_offset=self.kappa_draws + i0 * per_dist, dist_stride=per_dist,
                             kappa_scale=(r - (-r), -r), dist_scale=(b - (-b), -b))
            yield i0, _ready(kap, d, gen, genf)
        _advance(self.rng, self.kappa_draws + self.M * per_dist)

    def _jumped(self, draws: int) -> np.random.Generator:
        copy: Any = type(self.rng.bit_generator)()
        copy.state = self._start
        copy.advance(draws)
        return np.random.Generator(copy)

    def _draw_block(self, i0: int, i1: int, per_kappa: int, per_dist: int) -> tuple:
        kap = self._kappa(i1 - i0, self._jumped(i0 * per_kappa))
        if self.kappa_kept is not None:
            self.kappa_kept[i0:i1] = kap
        d = self.dist.realise(trials=self.trials, realisations=i1 - i0,
                              rng=self._jumped(self.kappa_draws + i0 * per_dist))
        return (kap, d, *no_draws())


def _advance(rng: np.random.Generator, draws: int) -> None:
    """Move ``rng`` on by ``draws`` 64-bit draws, as drawing that many doubles would: numpy's
    ``advance`` also drops a buffered 32-bit half (left by a 32-bit integer draw), which doubles
    leave alone, so it is put back."""
    bg: Any = rng.bit_generator
    before = bg.state
    bg.advance(draws)
    after = bg.state
    after["has_uint32"], after["uinteger"] = before["has_uint32"], before["uinteger"]
    bg.state = after


def _ready(*arrays: np.ndarray) -> Callable[[], tuple]:
    return lambda: arrays
