"""Finding the solvers: PICOS (and, through it, CVXOPT or any other conic solver it knows)."""

from __future__ import annotations

from typing import Any

from ..exceptions import SolverNotAvailableError

__all__ = ["import_picos", "available_solvers"]


def import_picos() -> Any:
    """Import PICOS (and check CVXOPT), raising :class:`SolverNotAvailableError` if missing."""
    try:
        import picos
    except ImportError as exc:  # pragma: no cover - exercised by monkeypatching in tests
        raise SolverNotAvailableError(
            "PICOS is needed for LMI synthesis: python -m pip install picos cvxopt") from exc
    return picos


def available_solvers() -> list[str]:
    """Names of the conic solvers PICOS finds installed."""
    return sorted(import_picos().available_solvers())
