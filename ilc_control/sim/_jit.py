"""How the kernels are compiled: cached, and without numba's runtime.

``_nrt=False`` is numba's (private, long-standing) option to compile without its runtime: no
array the code touches is reference-counted. Each count is an atomic instruction; in a single
30-trial run they were half of the kernel's time (perf: ``NRT_incref`` / ``NRT_decref``). Code so
compiled cannot allocate, so the kernels receive their work arrays from Python.
"""

from __future__ import annotations

from typing import Any

from numba import njit

__all__ = ["kernel_jit"]

# a dict, not keywords: numba's type stubs do not list its private options
_OPTIONS: dict[str, Any] = {"cache": True, "_nrt": False}


def kernel_jit(**options: Any) -> Any:
    """``numba.njit`` with the kernels' options and ``options`` (``nogil``, ``forceinline``)."""
    return njit(**_OPTIONS, **options)
