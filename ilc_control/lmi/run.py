"""One interior-point solve: CVXOPT's global options kept as they were, the KKT solvers tried in
turn, and the solver's ending read as designed, infeasible or a numerical failure.

A breakdown inside CVXOPT (a singular KKT system, a division by zero in its scaling update)
depends on the round-off of the machine's BLAS kernel, not on the LMI: another factorisation of
the same KKT system usually gets through. When every one has broken down, the program poses the
balanced problem once more (:mod:`.assemble`); only then is the solve a
:class:`~ilc_control.exceptions.NumericalFailureError`, never an infeasibility.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from .._progress import starting
from ..exceptions import InfeasibleDesignError, NumericalFailureError

__all__ = ["Run", "Solved", "run_solve", "check_status", "broke_down", "QR_ABOVE", "KKT_ORDER_SMALL", "KKT_ORDER_LARGE"]

# Up to this many scalar unknowns the LMI is solved with CVXOPT's LDL KKT solver first, above with
# QR first. LDL for the small LMIs of the paper (CVXOPT's default Cholesky first tries a
# factorisation that fails there); QR above (these programs have no equality constraints, which QR
# needs), 1.2-3.1x faster than LDL per design on plants of 4-12 states, the causal loops at tau = 4
# and 10 and the 2 x 2 reactor, with the same levels to 2e-6 relative.
QR_ABOVE = 20
# The order tried after a breakdown. "ldl2" and "chol" (PICOS's LDL-then-Cholesky) got (70) of the
# case study at radius 1 through on a BLAS kernel (AMD Zen, and OPENBLAS_CORETYPE=Haswell) whose
# round-off made "ldl" and "qr" divide by zero in CVXOPT's scaling update, with the value that
# "ldl" reaches under OPENBLAS_CORETYPE=Nehalem to 4e-8 relative.
KKT_ORDER_SMALL = ("ldl", "ldl2", "chol", "qr")
KKT_ORDER_LARGE = ("qr", "ldl", "ldl2", "chol")

#: serialises the solves; reentrant so that a solve may build another program
_SOLVER_LOCK = threading.RLock()

_NO_SOLUTION = ("infeasible", "unbounded", "infeasible or unbounded")


@dataclass
class Run:
    """What the solves of one call share: PICOS, the solver, whether a breakdown is retried, and the
    stages solved so far (each ``(label, primal, problem, seconds, solver's seconds)``)."""

    picos: Any
    solver: str
    fallback: bool
    stages: list[tuple] = field(default_factory=list)

    def fresh(self) -> Run:
        return Run(self.picos, self.solver, self.fallback)


class Solved(NamedTuple):
    """One solve: PICOS's solution, its seconds, the problem, its variables by name, the margin variable."""

    solution: Any
    seconds: float
    problem: Any
    variables: dict
    margin: Any


def run_solve(picos: Any, P: Any, solver: str, label: str, stages: list, *, fallback: bool, iterations: int,
              n_scalars: int, title: str) -> tuple[Any, float]:
    """Solve the PICOS problem ``P``; returns ``(solution, seconds)``.

    ``fallback=False`` tries the first KKT solver only (the bisections' conservative mode).
    """
    import cvxopt

    starting(f"{title}: {label}")
    # cvxopt.solvers.options is one global dict that PICOS writes on every solve: save, solve
    # and restore under one lock, or designs in threads leave each other's options behind
    with _SOLVER_LOCK:
        saved = dict(cvxopt.solvers.options)
        try:
            t0 = time.perf_counter()
            kkt: tuple[str, ...] = KKT_ORDER_SMALL if n_scalars <= QR_ABOVE else KKT_ORDER_LARGE
            kkt = kkt if fallback else kkt[:1]
            failures: list[str] = []
            sol = None
            for k in (kkt if solver == "cvxopt" else (None,)):
                try:
                    sol = P.solve(solver=solver, primals=None, duals=False, verbosity=0,
                                  max_iterations=iterations, **({"cvxopt_kktsolver": k} if k else {}))
                except (picos.SolutionFailure, ArithmeticError, ValueError) as exc:
                    failures.append(f"{k or solver}: {type(exc).__name__}: {exc}")
                    sol = None
                    continue
                if str(sol.primalStatus) == "failure" and k != kkt[-1]:
                    failures.append(f"{k}: primal status 'failure'")
                    continue
                break
            if sol is None:
                raise NumericalFailureError(
                    f"{title}: {label}: the solver broke down with every KKT solver tried"
                    f" ({'; '.join(failures)}); this is a numerical failure, not a proof of infeasibility")
            elapsed = time.perf_counter() - t0
        finally:
            # PICOS writes cvxopt.solvers.options on every CVXOPT solve and never restores them.
            cvxopt.solvers.options.clear()
            cvxopt.solvers.options.update(saved)
    stages.append((label, str(sol.primalStatus), str(sol.problemStatus), elapsed,
                   float(getattr(sol, "searchTime", float("nan")) or float("nan"))))
    return sol, elapsed


def broke_down(sol: Any) -> bool:
    """The solver failed (with every KKT solver tried) on a problem it did not find without solution."""
    return str(sol.primalStatus) == "failure" and str(sol.problemStatus) not in _NO_SOLUTION


def check_status(sol: Any, label: str, title: str) -> str:
    """The primal status of a solve that may have a solution; raises for the two that have none."""
    primal = str(sol.primalStatus)
    problem = str(sol.problemStatus)
    if primal == "failure" and problem not in _NO_SOLUTION:
        raise NumericalFailureError(
            f"{title}: {label}: the solver failed (primal {primal}, problem {problem}) with every KKT"
            " solver tried; this is a numerical failure, not a proof of infeasibility")
    if problem in _NO_SOLUTION or primal in ("infeasible", "empty"):
        raise InfeasibleDesignError(
            f"{title}: {label}: no solution (solver: primal {primal}, problem {problem})",
            status=problem if problem != "unknown" else primal)
    return primal
