"""The size of an LMI program before it is solved: what the solve will cost, estimated from the numbers
that decide it, so that a program too large for the machine is refused before PICOS builds it.

An interior-point iteration of CVXOPT on an SDP with ``n`` scalar unknowns and LMI blocks of sizes
``n_i`` forms and factors an ``n x n`` system from the ``S = sum n_i (n_i + 1) / 2`` constraint
entries: about ``n^2 S`` multiply-adds, and (the QR KKT solver used above a few unknowns) a dense
``S x n`` matrix. The time per solve is estimated as ``n^2 S / RATE``; RATE is measured (the
full-information bound at tau = 10, 20, 30, 0.9-2.3e8 per second for one solve on two cores of a
2026 cloud machine, see benchmarks/RESULTS.md), so the estimate says the order, not the second.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import check_memory
from ..exceptions import SlowSolveWarning
from .blocks import NumericOps

__all__ = ["LMISize", "lmi_size", "check_size", "RATE", "SLOW_SECONDS"]

#: multiply-adds (``n^2 S``) per second of one solve, the slowest of the measured ones (module docstring)
RATE = 1e8
#: an estimated solve longer than this warns (:class:`~ilc_control.SlowSolveWarning`) before it starts
SLOW_SECONDS = 30.0
#: the dense arrays of one QR KKT solve: the ``S x n`` matrix, its factor and a working copy
_DENSE_COPIES = 3


@dataclass(frozen=True)
class LMISize:
    """What one solve of a program costs, estimated before it is built.

    Attributes
    ----------
    unknowns : int
        Scalar unknowns ``n``.
    blocks : tuple of int
        The size of every LMI, positivity and bound constraint.
    entries : int
        ``S``: the distinct entries of the constraints (``sum n_i (n_i + 1) / 2``).
    memory : float
        Bytes of the dense arrays the solve forms (``3 * 8 * S * n``).
    seconds : float
        Estimated seconds of one solve (``n^2 S / RATE``); a minimisation is two or three solves.
    """

    unknowns: int
    blocks: tuple[int, ...]
    entries: int
    memory: float
    seconds: float

    def __str__(self) -> str:
        return (f"{self.unknowns} unknowns, LMI blocks {'+'.join(map(str, self.blocks))}, about"
                f" {self.memory / 2 ** 20:.3g} MiB and {self.seconds:.2g} s per solve")


def lmi_size(prog: Any) -> LMISize:
    """The size of ``prog`` (an :class:`~ilc_control.lmi.LMIProgram`), from its constraints evaluated in
    numpy at zero: milliseconds, where building the PICOS problem of a large program takes minutes."""
    ops = NumericOps()
    zero = prog.numeric({k: np.zeros((r, c)) for k, (_, r, c) in prog._vars.items()})
    fns = [fn for _, fn in prog._lmis] + [fn for _, fn in prog._positive] + [fn for _, fn, _ in prog._bounds]
    blocks = tuple(int(np.atleast_2d(fn(zero, ops)).shape[0]) for fn in fns)
    n = int(prog.n_scalars)
    entries = sum(b * (b + 1) // 2 for b in blocks)
    return LMISize(unknowns=n, blocks=blocks, entries=entries, memory=float(_DENSE_COPIES * 8 * entries * n),
                   seconds=float(n) ** 2 * entries / RATE)


def check_size(prog: Any) -> LMISize:
    """Refuse a program whose solve needs more memory than the limit (:class:`~ilc_control.TooLargeError`),
    warn of one estimated to take more than :data:`SLOW_SECONDS`; returns the size."""
    size = lmi_size(prog)
    check_memory(f"{prog.title} ({size})", size.memory,
                 "a shorter delay or a smaller model (the delayed plant's state grows with tau)")
    if size.seconds > SLOW_SECONDS:
        warnings.warn(f"{prog.title}: {size}; the estimate is the order, not the second", SlowSolveWarning,
                      stacklevel=4)
    return size
