"""Checks on user input, shared by the model classes.

Every check names the argument, what was expected and what came, so that a
user sees ``B: expected shape (2, 1), got (1, 2)`` rather than a numpy
broadcasting error three calls deeper.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from .exceptions import DimensionError, TooLargeError

#: The type of a matrix field of the model and law dataclasses: any array_like when the
#: object is built, a read-only float ``numpy.ndarray`` once it has been validated.
Matrix = Any


def refuse_complex(name: str, value: Any) -> None:
    """A complex array would be cut to its real part by ``dtype=float`` (with only numpy's
    ComplexWarning): refused instead."""
    if isinstance(value, complex) or (not isinstance(value, (str, bytes)) and np.iscomplexobj(value)):
        raise TypeError(f"{name}: expected real numbers, got complex values (their imaginary parts would be"
                        " dropped)")


def as_matrix(name: str, value: Any, shape: tuple[int | None, int | None] | None = None, *,
              allow_empty: bool = False) -> np.ndarray:
    """Return ``value`` as a finite, read-only 2-D float array.

    Scalars become 1x1 matrices and 1-D arrays become columns only when
    ``shape`` asks for a single column; otherwise a 1-D array is a row.
    ``shape`` entries may be ``None`` (any size).
    """
    if isinstance(value, (bool, np.bool_)) or (isinstance(value, np.ndarray) and value.dtype == bool):
        raise TypeError(f"{name}: expected a numeric array, got a boolean {value!r}")
    refuse_complex(name, value)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected a numeric array, got {type(value).__name__}") from exc
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if shape is not None and shape[1] == 1 and (shape[0] is None or shape[0] == arr.size):
            arr = arr.reshape(-1, 1)
        else:
            arr = arr.reshape(1, -1)
    elif arr.ndim > 2:
        raise DimensionError(f"{name}: expected a matrix (2-D), got an array of shape {arr.shape}")
    if shape is not None:
        want = tuple(shape)
        if any(w is not None and w != g for w, g in zip(want, arr.shape)):
            shown = tuple("any" if w is None else w for w in want)
            raise DimensionError(f"{name}: expected shape {shown}, got {arr.shape}")
    if arr.size == 0 and not allow_empty:
        raise DimensionError(f"{name}: expected a non-empty matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, got NaN or infinity")
    arr.setflags(write=False)
    return arr


def as_signal(name: str, value: Any, length: int, channels: int | None = None) -> np.ndarray:
    """Return a finite signal as a read-only ``(channels, length)`` array.

    A 1-D array is one channel.
    """
    refuse_complex(name, value)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected a numeric array, got {type(value).__name__}") from exc
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2:
        raise DimensionError(
            f"{name}: expected shape (samples,) or (channels, samples), got {arr.shape}")
    if arr.shape[1] != length or (channels is not None and arr.shape[0] != channels):
        want = (channels if channels is not None else "channels", length)
        raise DimensionError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, got NaN or infinity")
    arr.setflags(write=False)
    return arr


def as_int(name: str, value: Any, *, minimum: int | None = None) -> int:
    """Return ``value`` as a Python int, refusing floats, bools and strings."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {value!r} ({type(value).__name__})")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value}")
    return value


def as_positive_float(name: str, value: Any, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name}: expected a real number, got {value!r} ({type(value).__name__})")
    value = float(value)
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name}: expected a finite number {bound}, got {value}")
    return value


def as_real(name: str, value: Any) -> float:
    """A finite real number (not a bool), as float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name}: expected a real number, got {value!r} ({type(value).__name__})")
    out = float(value)
    if not np.isfinite(out):
        raise ValueError(f"{name}: expected a finite number, got {value}")
    return out


def as_seed(name: str, value: Any) -> Any:
    """An int >= 0, a ``numpy.random.Generator`` or None."""
    if value is None or isinstance(value, np.random.Generator):
        return value
    return as_int(name, value, minimum=0)


#: the smallest relative tolerance accepted (double precision carries about 16 digits)
MIN_TOLERANCE = 1e-12


def as_tolerance(name: str, value: Any) -> float:
    """A relative tolerance in [1e-12, 1): below, a bisection would outrun float spacing and never end."""
    tol = as_positive_float(name, value)
    if not MIN_TOLERANCE <= tol < 1:
        raise ValueError(f"{name}: expected a relative tolerance in [{MIN_TOLERANCE:g}, 1), got {tol!r}")
    return tol


def as_limits(name: str, value: Any, m: int) -> np.ndarray | None:
    """An actuator limit: None, one number for every input, or ``m`` numbers (NaN refused)."""
    if value is None:
        return None
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(m, float(arr[0]))
    if arr.shape != (m,) or np.any(np.isnan(arr)):
        raise ValueError(f"{name}: expected a number or {m} numbers (one per input), got {value!r}")
    return arr


def choice(name: str, value: Any, options: tuple[str, ...] | list[str]) -> str:
    """Check that ``value`` is one of ``options`` (strings)."""
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name}: expected one of {', '.join(map(repr, options))}, got {value!r}")
    return value


def _default_memory_limit() -> int:
    """Half the physical memory (8 GiB if it cannot be read)."""
    import os

    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")) // 2
    except (AttributeError, ValueError, OSError):   # pragma: no cover - not POSIX
        return 8 * 2 ** 30


#: The largest allocation (bytes) a single call may plan; change it with ``ilc_control.set_memory_limit``.
MEMORY = {"limit": _default_memory_limit()}


def check_memory(what: str, nbytes: float, advice: str) -> None:
    """Refuse, before allocating, a request estimated at more than the memory limit."""
    if nbytes > MEMORY["limit"]:
        raise TooLargeError(f"{what} needs about {nbytes / 2 ** 30:.3g} GiB, above the limit of"
                            f" {MEMORY['limit'] / 2 ** 30:.3g} GiB: {advice} (or raise the limit with"
                            " ilc_control.set_memory_limit)")


def set_memory_limit(nbytes: int) -> int:
    """Set the largest allocation (bytes) one call may plan; returns the previous limit."""
    old = MEMORY["limit"]
    MEMORY["limit"] = as_int("nbytes", nbytes, minimum=1)
    return old
