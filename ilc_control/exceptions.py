"""The package's exception and warning types.

They are few and each is built on the builtin a caller would already catch:
a wrong shape is a ``ValueError``, a design that has no solution is a
``RuntimeError``, a missing solver is an ``ImportError``.
"""

from __future__ import annotations



__all__ = [
    "DimensionError",
    "DelayMismatchError",
    "InsufficientDataError",
    "NotDiscreteTimeError",
    "DesignError",
    "InfeasibleDesignError",
    "NumericalFailureError",
    "CertificateError",
    "SolverNotAvailableError",
    "InaccurateSolutionWarning",
    "DivergenceWarning",
    "ModelWarning",
    "SlowSolveWarning",
    "TooLargeError",
    "UnsafeCommandError",
    "StoreError",
    "StoreTamperedError",
    "StoreLockedError",
    "StoreWarning",
]


class DimensionError(ValueError):
    """An array or system has the wrong shape for where it is used."""


class DelayMismatchError(ValueError):
    """A law built for one input delay was asked to run, or be simulated, where the plant's delay is
    one it does not cover (outside the process's ``tau_range``, or a path that runs one delay only)."""


class InsufficientDataError(ValueError):
    """Records too short or too poorly excited to estimate what was asked (e.g. an input delay)."""


class NotDiscreteTimeError(ValueError):
    """A continuous-time system was given where a discrete-time one is needed."""


class DesignError(RuntimeError):
    """An LMI design or certificate returned nothing: the base of the two reasons why.

    Catch :class:`InfeasibleDesignError` for "the LMI has no solution" and
    :class:`NumericalFailureError` for "the solver broke down, nothing is known"; this
    class catches both.

    Attributes
    ----------
    status : str
        The solver's own status string (for example ``"infeasible"`` or
        ``"unknown"``), ``"certificate failed"`` when the solver reported a
        solution that does not satisfy the LMI when re-evaluated, or
        ``"numerical failure"``.
    """

    def __init__(self, message: str, status: str | None = None) -> None:
        super().__init__(message)
        self.status = status


class InfeasibleDesignError(DesignError):
    """An LMI design has no (certified) solution: the solver's certificate of infeasibility,
    or a largest strict margin that is not positive."""


class NumericalFailureError(DesignError):
    """The solver broke down (a singular KKT system, a division by zero inside CVXOPT, a stop
    without a feasible point) on every KKT solver and scaling tried: this says nothing about
    feasibility. It depends on the floating-point details (the BLAS kernel) of the machine."""

    def __init__(self, message: str, status: str | None = "numerical failure") -> None:
        super().__init__(message, status)


class CertificateError(InfeasibleDesignError):
    """The solver reported success but the LMI re-evaluated at its solution fails."""


class SolverNotAvailableError(ImportError):
    """The requested conic solver (or PICOS itself) is not installed."""


class UnsafeCommandError(RuntimeError):
    """A runtime controller refused to issue a command that is not finite; the trial was aborted and the
    learning state is the one before it."""


class StoreError(ValueError):
    """A store (an experiment's or a sweep's JSON-lines file) that cannot be used as asked: another
    experiment's or sweep's, not a store at all, written by an older schema, or out of order. The
    message names the file, the line and what to do."""


class StoreTamperedError(StoreError):
    """A stored line whose content no longer matches its checksum (edited, or corrupted on disk): an
    experiment refuses to learn on from it."""


class StoreLockedError(StoreError):
    """Another run holds the store's lock (it is writing the file now); the message names it."""


class StoreWarning(UserWarning):
    """A store was read with a reservation: lines dropped and recomputed (a sweep), or a plant that
    the store cannot identify, so a resume cannot check it is the same plant."""


class InaccurateSolutionWarning(UserWarning):
    """The solver stopped short of its tolerances but the certificate still holds."""


class DivergenceWarning(UserWarning):
    """A simulated error grew past its bound or overflowed; the result marks the realisations."""


class ModelWarning(UserWarning):
    """A model the toolbox accepts but with which a law or a measure cannot work as intended."""


class SlowSolveWarning(UserWarning):
    """An LMI whose solve is estimated, before it starts, to take longer than half a minute (the message
    gives its size and the estimate); a program whose solve would not fit in memory is refused instead
    (:class:`TooLargeError`)."""


class TooLargeError(MemoryError):
    """A request whose memory estimate is above :data:`ilc_control.memory_limit` (checked before
    anything is allocated; the message says how much and what to do): a simulation's arrays, or the
    dense arrays of an LMI's solve (estimated from its size before PICOS builds it)."""
