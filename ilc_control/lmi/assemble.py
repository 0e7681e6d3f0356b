"""A program's PICOS problem: its variables, its constraints with their strict margin, its objective.

Posed as written, or *balanced*: every strict constraint ``M < -t I`` as ``c M < -c t I``, with ``c``
one over the size of its data. The feasible set and the optimum are the same; the round-off of the
interior-point iterations is not, which is what a retry after a solver's breakdown needs.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from .blocks import NumericOps, PicosOps

__all__ = ["picos_problem", "constraint_scales"]


def _scaler(prog: Any) -> Any:
    """``scale(fn)``: one over the size of ``fn``'s data, the largest entry of its value at zero and
    of what unit variables (identity, ones, 1) add to it."""
    ops = NumericOps()
    zero = prog.numeric({k: np.zeros((r, c)) for k, (_, r, c) in prog._vars.items()})
    unit = prog.numeric({k: (np.eye(r) if kind == "symmetric" else np.ones((r, c)))
                         for k, (kind, r, c) in prog._vars.items()})

    def scale(fn):
        M0 = np.atleast_2d(fn(zero, ops))
        size = max(float(np.max(np.abs(M0))), float(np.max(np.abs(np.atleast_2d(fn(unit, ops)) - M0))))
        return 1.0 / size if np.isfinite(size) and size > 0 else 1.0

    return scale


def constraint_scales(prog: Any) -> tuple[list[float], list[float]]:
    """A factor per strict constraint (LMIs, then positivity constraints) that brings its data to unit size."""
    scale = _scaler(prog)
    return [scale(fn) for _, fn in prog._lmis], [scale(fn) for _, fn in prog._positive]


def picos_problem(prog: Any, picos: Any, *, margin: Any = None, objective: Any = None, cap: Any = None,
                  sense: str = "min", balanced: bool = False) -> tuple[Any, dict, Any]:
    """Build a PICOS problem. ``margin=None`` makes the margin a variable ``t`` to maximise.

    ``balanced``: every strict constraint ``M < -t I`` is posed as ``c M < -c t I`` with ``c`` from
    :func:`constraint_scales`, and an objective is normalised the same way: the same feasible set and
    the same optimum, other round-off (the retry after a breakdown). ``P.ilc_objective_scale`` is the
    objective's factor: the optimal value is ``P.value / P.ilc_objective_scale``."""
    ops = PicosOps(picos)
    pv = {}
    for name, (kind, r, c) in prog._vars.items():
        if kind == "symmetric":
            pv[name] = picos.SymmetricVariable(name, r)
        elif kind == "full":
            pv[name] = picos.RealVariable(name, (r, c))
        else:
            pv[name] = picos.RealVariable(name)
    v = SimpleNamespace(**pv)
    P = picos.Problem()
    t = picos.RealVariable("margin") if margin is None else margin
    if balanced:
        lmi_scales, positive_scales = constraint_scales(prog)
    else:
        lmi_scales, positive_scales = [1.0] * len(prog._lmis), [1.0] * len(prog._positive)
    for (name, fn), c in zip(prog._lmis, lmi_scales):
        M = fn(v, ops)
        P.add_constraint(c * M << -(c * t) * picos.Constant(np.eye(M.shape[0])))
    for (name, fn), c in zip(prog._positive, positive_scales):
        X = fn(v, ops)
        P.add_constraint(c * X >> (c * t) * picos.Constant(np.eye(X.shape[0])))
    for name, fn, upper in prog._bounds:
        X = fn(v, ops)
        P.add_constraint(X << upper * picos.Constant(np.eye(X.shape[0])))
    if cap is not None:
        fn, limit = cap
        P.add_constraint(fn(v, ops) <= limit)
    if margin is None:
        P.add_constraint(t <= 1.0)
        P.set_objective("max", t)
    else:
        c = _scaler(prog)(objective) if balanced else 1.0
        P.set_objective(sense, c * objective(v, ops))
        P.ilc_objective_scale = c
    return P, pv, t
