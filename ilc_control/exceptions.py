"""The package's exception and warning types, and the vocabulary of a design's status.

Each is built on the builtin a caller would already catch: a wrong shape is a ``ValueError``, a design
that has no solution is a ``RuntimeError``, a missing solver is an ``ImportError``. The tree::

    ValueError
        DimensionError             an array or system of the wrong shape
        DelayMismatchError         a law asked to run on a delay it does not cover
        InsufficientDataError      records too short or too poorly excited to estimate from
        NotDiscreteTimeError       a continuous-time system where a discrete one is needed
        StoreError                 a store that cannot be used as asked
            StoreTamperedError     a stored line that no longer matches its checksum
            StoreLockedError       another run holds the store
    RuntimeError
        DesignError                an LMI design or certificate returned nothing (``.status``)
            InfeasibleDesignError  no (certified) solution: the LMI has none
                StrictlyInfeasibleError  the LMI alone, without its objective, has no strict solution
            NumericalFailureError  the solver broke down: nothing is known
            CertificateError       an answer contradicted by an independent check: the solver's
                                   solution fails its numpy re-check, a design its own checks, a
                                   certificate a destabilising witness
        UnsafeCommandError         a runtime refused to issue a command that is not finite
    MemoryError
        TooLargeError              a request above the memory limit, refused before it is allocated
    ImportError
        SolverNotAvailableError    the conic solver (or PICOS) is not installed
    UserWarning
        InaccurateSolutionWarning, DivergenceWarning, ModelWarning, SlowSolveWarning, StoreWarning

A search that asks "is there a certified solution here?" (a bisection, a line search) treats
:data:`NOT_CERTIFIED` as "no": an infeasible LMI, or a solution whose re-check failed. A caller that
catches :class:`InfeasibleDesignError` does not catch a :class:`CertificateError`.
"""

from __future__ import annotations

__all__ = [
    "DimensionError",
    "DelayMismatchError",
    "InsufficientDataError",
    "NotDiscreteTimeError",
    "DesignError",
    "InfeasibleDesignError",
    "StrictlyInfeasibleError",
    "NumericalFailureError",
    "CertificateError",
    "NOT_CERTIFIED",
    "Status",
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


class Status:
    """Every :attr:`DesignError.status`, by group (cvxpy keeps its solver statuses the same way).

    ``NO_SOLUTION``: the LMI (or the structure) has no certified solution; ``NOTHING_KNOWN``: the solver
    stopped without a verdict; ``CONTRADICTED``: an answer failed an independent check. A solver's own
    word is mapped by :meth:`of_solver` (its text stays in the message).
    """

    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"                                 # the dual is: the primal LMI has no solution
    INFEASIBLE_OR_UNBOUNDED = "infeasible or unbounded"
    NO_STRICT_MARGIN = "infeasible (no strict margin)"      # only the boundary of the closed set
    BEYOND_BOUND = "beyond the full-information bound"      # no causal controller certifies that radius
    NOT_CERTIFIED_ON_LOOP = "not certified on the loop that runs"
    RANGE_NOT_COVERED = "delay range not covered"
    NOT_AFFINE = "not affine"                               # a joint design's certificate in its gains
    NUMERICAL_FAILURE = "numerical failure"
    UNKNOWN = "unknown"                                     # the solver ended short of optimal
    CERTIFICATE_FAILED = "certificate failed"               # the solver's solution fails the re-check
    CHECK_FAILED = "check failed"                           # a design fails its independent checks
    CONTRADICTION = "contradiction"                         # certified, and a witness destabilises

    NO_SOLUTION = frozenset({INFEASIBLE, UNBOUNDED, INFEASIBLE_OR_UNBOUNDED, NO_STRICT_MARGIN, BEYOND_BOUND,
                             NOT_CERTIFIED_ON_LOOP, RANGE_NOT_COVERED, NOT_AFFINE})
    NOTHING_KNOWN = frozenset({NUMERICAL_FAILURE, UNKNOWN})
    CONTRADICTED = frozenset({CERTIFICATE_FAILED, CHECK_FAILED, CONTRADICTION})
    ALL = NO_SOLUTION | NOTHING_KNOWN | CONTRADICTED

    #: what PICOS reports, as this vocabulary says it
    _SOLVER = {"infeasible": INFEASIBLE, "empty": INFEASIBLE, "unbounded": UNBOUNDED,
               "infeasible or unbounded": INFEASIBLE_OR_UNBOUNDED, "failure": NUMERICAL_FAILURE}

    @classmethod
    def of_solver(cls, text: str) -> str:
        """A solver's status (or a radius program's ending) in this vocabulary; anything else is UNKNOWN."""
        return text if text in cls.ALL else cls._SOLVER.get(str(text), cls.UNKNOWN)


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
        One of :class:`Status` (a solver's own word mapped by :meth:`Status.of_solver`; its text is in
        the message); each subclass has its default.
    """

    default_status = Status.UNKNOWN

    def __init__(self, message: str, status: str | None = None) -> None:
        super().__init__(message)
        self.status = self.default_status if status is None else Status.of_solver(status)


class InfeasibleDesignError(DesignError):
    """An LMI design has no (certified) solution: the solver's certificate of infeasibility,
    or a largest strict margin that is not positive."""

    default_status = Status.INFEASIBLE


class StrictlyInfeasibleError(InfeasibleDesignError):
    """The LMI alone, without the objective, has no strict solution: the diagnosis after a minimisation
    that ended short of optimal and whose back-off failed (a capped minimisation is not rerun then)."""


class NumericalFailureError(DesignError):
    """The solver broke down (a singular KKT system, a division by zero inside CVXOPT, a stop
    without a feasible point) on every KKT solver and scaling tried: this says nothing about
    feasibility. It depends on the floating-point details (the BLAS kernel) of the machine."""

    default_status = Status.NUMERICAL_FAILURE


class CertificateError(DesignError):
    """An answer contradicted by an independent check: the solver reported success but the LMI
    re-evaluated at its solution fails (``"certificate failed"``), a design fails its own checks
    (``"check failed"``), or a certificate holds where a destabilising witness is found
    (``"contradiction"``). Beside :class:`InfeasibleDesignError`, not under it: it says the numbers
    or the theory are wrong, not that there is no solution."""

    default_status = Status.CERTIFICATE_FAILED


#: what a search for a certified point treats as "none here": no solution, or one whose re-check failed
NOT_CERTIFIED = (InfeasibleDesignError, CertificateError)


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
