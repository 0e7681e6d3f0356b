"""numpy's PCG64 inside the kernels: kappa(t) and the non-repetitive disturbance drawn as they are used.

A Monte-Carlo run with fresh kappa used to draw every number into an array (6 M doubles for
1000 x 30 trials: written, then read back across the realisation axis by the kernel). Here the
block kernels draw each trial's numbers themselves, **bitwise** the numbers numpy's
``Generator(PCG64).random`` gives: the same 128-bit linear congruential step (numpy's multiplier
and the generator's increment), the same XSL-RR output, the same 53-bit double; kappa is then
``u * (r - (-r)) + (-r)`` and the disturbance ``(-b + (b - (-b)) u) + d_rep``, numpy's
``uniform`` (and the in-place scaling that replaced it) operation for operation. The stream is
the one a whole-array draw makes: realisation i's kappa starts ``i * depth * T`` draws in, its
disturbance after all of kappa. Each realisation carries its own generator state, one LCG jump
(``s -> A s + C``, computed once per run) from the previous realisation's start.

Without unsigned 128-bit integers in numba, a state is a pair of uint64 (high, low) words and
the products are assembled from 32-bit halves. Every constant is a ``np.uint64``: numba turns
uint64-with-int64 arithmetic into floating point.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ._jit import kernel_jit

__all__ = ["MULTIPLIER", "KAPPA_DRAWN_ONCE", "KAPPA_DRAWN_PER_TRIAL", "jump", "split", "no_draws", "spec"]

#: numpy's PCG64 multiplier (PCG_DEFAULT_MULTIPLIER_128)
MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645
_MASK128 = (1 << 128) - 1
_MASK64 = (1 << 64) - 1
#: kappa modes of a draw spec (0: read from the kappa array)
KAPPA_DRAWN_ONCE, KAPPA_DRAWN_PER_TRIAL = 1, 2

_LOW32 = np.uint64(0xFFFFFFFF)
_S11, _S32, _S58, _S63, _S64 = np.uint64(11), np.uint64(32), np.uint64(58), np.uint64(63), np.uint64(64)
_ONE = np.uint64(1)
_MULT_HI, _MULT_LO = np.uint64(MULTIPLIER >> 64), np.uint64(MULTIPLIER & _MASK64)
_TO_DOUBLE = 1.0 / 9007199254740992.0     # 2**-53, numpy's next_double


def jump(mult: int, plus: int, delta: int) -> tuple[int, int]:
    """``(A, C)`` with ``s -> A s + C`` the map ``s -> mult s + plus`` applied ``delta`` times, mod 2**128
    (the doubling of F. B. Brown, "Random number generation with arbitrary strides", 1994, as numpy's
    ``advance``)."""
    acc_mult, acc_plus = 1, 0
    while delta > 0:
        if delta & 1:
            acc_mult, acc_plus = (acc_mult * mult) & _MASK128, (acc_plus * mult + plus) & _MASK128
        plus = ((mult + 1) * plus) & _MASK128
        mult = (mult * mult) & _MASK128
        delta >>= 1
    return acc_mult, acc_plus


def split(value: int) -> tuple[int, int]:
    """The (high, low) 64-bit words of a 128-bit integer."""
    return value >> 64, value & _MASK64


def no_draws() -> tuple[np.ndarray, np.ndarray]:
    """The draw spec of a block that reads its kappa and disturbance from arrays."""
    return np.zeros(16, dtype=np.uint64), np.zeros(4)


@lru_cache(maxsize=64)
def _jump_cached(inc: int, delta: int) -> tuple[int, int]:
    # the realisation strides repeat from block to block and run to run
    return jump(MULTIPLIER, inc, delta)


def _at(state: int, inc: int, delta: int) -> int:
    A, C = _jump_cached(inc, delta)
    return (A * state + C) & _MASK128


def spec(state: int, inc: int, *, kappa_mode: int, kappa_offset: int, kappa_stride: int, dist_drawn: bool,
         dist_offset: int, dist_stride: int, kappa_scale: tuple[float, float],
         dist_scale: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A block's draw spec, for a generator at ``(state, inc)`` whose block starts ``kappa_offset``
    (``dist_offset``) draws in: uint64 words ``[kappa mode, dist drawn, kappa state (2), kappa
    jump A (2), C (2), dist state (2), dist jump A (2), C (2), increment (2)]`` (the states those
    of the block's first realisation, the jumps from one realisation's start to the next) and the
    doubles ``[kappa width, kappa low, dist width, dist low]``."""
    words = [kappa_mode, int(dist_drawn)]
    for offset, stride in ((kappa_offset, kappa_stride), (dist_offset, dist_stride)):
        A, C = _jump_cached(inc, stride)
        words += [*split(_at(state, inc, offset)), *split(A), *split(C)]
    words += [*split(inc)]
    return np.array(words, dtype=np.uint64), np.array([*kappa_scale, *dist_scale], dtype=np.float64)


@kernel_jit(forceinline=True)
def _mulhi(a, b):
    # the high 64 bits of the 128-bit product of two uint64
    a0, a1 = a & _LOW32, a >> _S32
    b0, b1 = b & _LOW32, b >> _S32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _S32) + (p01 & _LOW32) + (p10 & _LOW32)
    return p11 + (p01 >> _S32) + (p10 >> _S32) + (mid >> _S32)


@kernel_jit(forceinline=True)
def _affine(hi, lo, a_hi, a_lo, c_hi, c_lo):
    # (hi, lo) * (a_hi, a_lo) + (c_hi, c_lo) mod 2**128
    p_lo = lo * a_lo
    p_hi = _mulhi(lo, a_lo) + hi * a_lo + lo * a_hi
    s_lo = p_lo + c_lo
    carry = _ONE if s_lo < p_lo else _ONE - _ONE
    return p_hi + c_hi + carry, s_lo


@kernel_jit(forceinline=True)
def _next_double(state, row, i, inc_hi, inc_lo):
    # numpy's PCG64 next_double for the generator at state[row : row + 2, i], advanced in place
    hi, lo = _affine(state[row, i], state[row + 1, i], _MULT_HI, _MULT_LO, inc_hi, inc_lo)
    state[row, i] = hi
    state[row + 1, i] = lo
    x = hi ^ lo
    rot = hi >> _S58
    out = (x >> rot) | (x << ((_S64 - rot) & _S63))
    return np.float64(out >> _S11) * _TO_DOUBLE


@kernel_jit()
def _start_states(gen, state):
    # state (4, Mb): the kappa and disturbance generators of each realisation, from the block's first
    for g, row in ((2, 0), (8, 2)):
        hi, lo = gen[g], gen[g + 1]
        for i in range(state.shape[1]):
            state[row, i] = hi
            state[row + 1, i] = lo
            hi, lo = _affine(hi, lo, gen[g + 2], gen[g + 3], gen[g + 4], gen[g + 5])


@kernel_jit()
def _draw_kappa(gen, genf, state, k, kap, kappa_out, i0):
    # kap[t, i] for trial k (the realisations innermost, so the compiler can run them side by side);
    # kept in kappa_out[i0 + i, k] when it has rows
    width, low = genf[0], genf[1]
    for t in range(kap.shape[0]):
        for i in range(kap.shape[1]):
            kap[t, i] = _next_double(state, 0, i, gen[14], gen[15]) * width + low
    if kappa_out.shape[0] > 0:
        for i in range(kap.shape[1]):
            for t in range(kap.shape[0]):
                kappa_out[i0 + i, k, t] = kap[t, i]


@kernel_jit()
def _draw_disturbance(gen, genf, state, dist, dd):
    # dd[t, c, i] = uniform(-b, b) + d_rep[c, t], drawn channel by channel, sample by sample (numpy's C order)
    width, low = genf[2], genf[3]
    for c in range(dd.shape[1]):
        for t in range(dd.shape[0]):
            base = dist[0, 0, c, t]
            for i in range(dd.shape[2]):
                dd[t, c, i] = (low + width * _next_double(state, 2, i, gen[14], gen[15])) + base
