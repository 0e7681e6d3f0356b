"""Kelley's cutting planes in a trust box: the least of a convex function of a few variables from its values and
subgradients (Kelley, "The cutting-plane method for solving convex programs", J. SIAM 8(4), 703-712, 1960;
the box about the best point as in trust-region bundle methods, Kiwiel, Methods of Descent for
Nondifferentiable Optimization, Springer 1985).

The sector test of :mod:`.moving_delay` needs it: its value, the largest eigenvalue of a Schur complement,
is a supremum of forms affine in its multipliers, so convex in them but not smooth where that eigenvalue is
repeated (on the case study the gradient turns sharply there, and a quasi-Newton descent, BFGS with
backtracking, stalled at 0.0039 on a law a simplex search certified at -0.0115). Each evaluation of such a
function gives a plane below it everywhere; the planes' maximum is a model the next point minimises, a
linear programme of a few variables.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linprog

__all__: list[str] = []         # the sector test imports cutting_planes by name


#: where the search stops: the planes' model within this (relative, at least absolute) of the value at the
#: box's centre
CUTS_GAP = 1e-5


def cutting_planes(value: Any, x: np.ndarray, reach: Any, budget: int) -> np.ndarray:
    """Kelley's cutting planes in a trust box: ``value(x) = (f, g)``, ``f`` convex and ``g`` a subgradient, or
    outside its domain ``f`` infinite and ``g = (h, a)``, an affine form ``h + a (y - x)`` of the domain's
    that must stay positive; each step minimises the largest of the planes ``f_i + g_i (y - x_i)`` over a box
    about the best point, the walls' forms kept positive (a linear programme), evaluates there, keeps the
    plane (or the wall), and moves to it where the value fell by a tenth of what the planes predicted. The
    box's half-width is a fraction (below 1, so the multipliers that must stay positive do) of ``reach(x)``,
    each variable's scale: halved where the value did not fall, grown where it fell. Returns the point of the
    least value found."""
    f, g = value(x)
    if not np.isfinite(f):
        return x
    planes: list[tuple[np.ndarray, float, np.ndarray]] = [(x.copy(), f, g)]
    walls: list[tuple[np.ndarray, float, np.ndarray]] = []
    width, used, best = 0.5, 1, (f, x)
    n = x.size
    while used < budget:
        half = width * reach(x)
        lo, hi = x - half, x + half
        # the planes below the value, s >= f_i + g_i (y - x_i), and the walls' forms kept above a tenth of
        # their value at the box's centre (positive there: the form is exact, the centre in the domain), so
        # that the step stays inside: h_i + a_i (y - x_i) >= 0.1 (h_i + a_i (x - x_i))
        A = np.array([np.r_[gi, -1.0] for _, _, gi in planes] + [np.r_[-ai, 0.0] for _, _, ai in walls])
        b = np.array([gi @ xi - fi for xi, fi, gi in planes] +
                     [0.9 * (hw + ai @ (x - xi)) - ai @ x for xi, hw, ai in walls])
        lp = linprog(np.r_[np.zeros(n), 1.0], A_ub=A, b_ub=b, bounds=list(zip(lo, hi)) + [(None, None)],
                     method="highs")
        if lp.status != 0:
            break
        y, model = lp.x[:n], float(lp.x[n])
        if f - model < CUTS_GAP * max(1.0, abs(f)):
            break
        fy, gy = value(y)
        used += 1
        if not np.isfinite(fy):
            walls.append((y, gy[0], gy[1]))          # the wall's form keeps the next steps off it
            continue
        planes.append((y, fy, gy))
        if fy < best[0]:
            best = (fy, y)                           # a step too short to move the box may still be the best
        if fy <= f - 0.1 * (f - model):
            x, f = y, fy
            width = min(2.0 * width, 0.9)
        else:
            width *= 0.5
    return best[1]
