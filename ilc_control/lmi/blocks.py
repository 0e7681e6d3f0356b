"""Symmetric block matrices written the paper's way: upper blocks only, (*) below.

An LMI is written once, as a function of its variables, and evaluated twice:
with PICOS expressions to be solved, and with the returned numbers to be
re-checked (the certificate). :class:`NumericOps` and :class:`PicosOps` are the
two evaluations; a builder only uses ``ops.c`` (a constant), ``ops.mm`` (matrix
product: PICOS spells it ``*`` and numpy ``@``, and PICOS's ``@`` is a Kronecker
product), ``ops.zeros``, ``ops.eye``, ``ops.block`` and ``ops.sym``, plus ``+``,
``-``, ``.T`` and ``*`` by a scalar.
"""

from __future__ import annotations

from typing import Any

from functools import reduce

import numpy as np

from ..exceptions import DimensionError

__all__ = ["NumericOps", "PicosOps"]


def _shape(x):
    s = tuple(x.shape)
    return s if len(s) == 2 else (s + (1, 1))[:2]


class _Ops:
    def sym(self, upper, name="LMI"):
        """The symmetric matrix whose upper triangle is ``upper``.

        ``upper[i]`` lists the blocks ``(i, i), (i, i+1), ...``; ``None`` is a zero
        block. Every block's shape is checked against the diagonal sizes, so a
        wrongly transcribed block fails here with its position named.
        """
        nb = len(upper)
        for i, row in enumerate(upper):
            if len(row) != nb - i:
                raise DimensionError(f"{name}: block row {i} has {len(row)} blocks, expected {nb - i}")
        sizes = []
        for i in range(nb):
            d = upper[i][0]
            if d is None:
                raise DimensionError(f"{name}: diagonal block ({i}, {i}) may not be None")
            r, c = _shape(d)
            if r != c:
                raise DimensionError(f"{name}: diagonal block ({i}, {i}) is {r}x{c}, not square")
            sizes.append(r)
        rows = []
        for i in range(nb):
            row = []
            for j in range(nb):
                if j >= i:
                    b = upper[i][j - i]
                    if b is None:
                        b = self.zeros(sizes[i], sizes[j])
                    elif _shape(b) != (sizes[i], sizes[j]):
                        raise DimensionError(
                            f"{name}: block ({i}, {j}) is {_shape(b)}, expected {(sizes[i], sizes[j])}")
                else:
                    b = upper[j][i - j]
                    b = self.zeros(sizes[i], sizes[j]) if b is None else b.T
                row.append(b)
            rows.append(row)
        return self.block(rows)


class NumericOps(_Ops):
    """Evaluate builders with numpy arrays."""

    def mm(self, *factors: Any) -> Any:
        return reduce(lambda a, b: a @ b, factors)

    def c(self, a: Any) -> Any:
        return np.atleast_2d(np.asarray(a, dtype=float))

    def zeros(self, r: int, c: int) -> Any:
        return np.zeros((r, c))

    def eye(self, n: int) -> Any:
        return np.eye(n)

    def block(self, rows: list) -> Any:
        return np.block([[np.atleast_2d(np.asarray(b, dtype=float)) for b in row] for row in rows])


class PicosOps(_Ops):
    """Evaluate builders with PICOS expressions."""

    def __init__(self, picos: Any) -> None:
        self.picos = picos

    def mm(self, *factors: Any) -> Any:
        return reduce(lambda a, b: a * b, factors)

    def c(self, a: Any) -> Any:
        return self.picos.Constant(np.atleast_2d(np.asarray(a, dtype=float)))

    def zeros(self, r: int, c: int) -> Any:
        return self.picos.Constant(np.zeros((r, c)))

    def eye(self, n: int) -> Any:
        return self.picos.Constant(np.eye(n))

    def block(self, rows: list) -> Any:
        return self.picos.block(rows)
