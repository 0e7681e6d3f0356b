"""A law in the kernels' form: one named structure per law, whose fields are the kernels' leading
arguments in their order, the kernels that run it and the work arrays they are given.

The compiled kernels take their arrays positionally (numba compiles a signature of plain arrays and
scalars); a :class:`typing.NamedTuple` is passed as ``kernel(*form, ...)`` at no cost, and everything
else reads it by name. :func:`check_kernel_arguments` holds the one place where the fields and the
kernels' parameters are compared (the suite calls it): swapping two gains of the same shape in a
kernel's signature, or in a form, fails there instead of passing every shape check.
"""

from __future__ import annotations

import inspect
from typing import Any, NamedTuple

import numpy as np

from .kernel import _direct_block, _indirect_block
from .serial import _direct_serial, _indirect_serial

__all__ = ["IndirectForm", "DirectForm", "kernels_of", "work_of", "check_kernel_arguments"]


class IndirectForm(NamedTuple):
    """The indirect law (observer, predictor, ``u = K1 y_r + G x_p``, the PD set-point update (23),
    filtered) on a plant ``(A, B, C, Bd)`` with its uncertainty's rank-one parts ``dA1, dB1``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Bd: np.ndarray
    dA1: np.ndarray
    dB1: np.ndarray
    L: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    G: np.ndarray                   # K2 - K1 C: the inner law on the predicted state
    K3: np.ndarray
    K4: np.ndarray
    elead: int                      # the learning's error lead
    qpole: float                    # the zero-phase learning filter's pole (0: none)
    Atau: np.ndarray                # A^tau
    Phi: np.ndarray                 # the predictor's (tau, n, m) input weights
    AtL: np.ndarray                 # A^tau L
    measured: bool                  # K1 on the measured output (delay-free model, augmented structure)
    lead: int                       # the command issued at t reads y_r(t + lead)
    start: int                      # the plant runs from t = start (-lead for an augmented plant)
    r: np.ndarray                   # the reference, (p, T)


class DirectForm(NamedTuple):
    """The direct law (60): observer, predictor, ``u_k = u_k-1 + Kd1 x_p + Kd2 (x_p - x_p,k-1) + Kd3 e``
    (with a filter or lead: the feed-forward ``u_k - Kd1 x_p,k`` learnt as ``Q (. + PD e_k(t + lead))``)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Bd: np.ndarray
    dA1: np.ndarray
    dB1: np.ndarray
    Ld: np.ndarray
    Kd1: np.ndarray
    Kd2: np.ndarray
    Kd3: np.ndarray
    elead: int                      # the learning's error lead (beyond tau)
    qpole: float                    # the zero-phase learning filter's pole over the feed-forward (0: none)
    Atau: np.ndarray
    Phi: np.ndarray
    AtL: np.ndarray
    feedback0: bool                 # trial 0 runs u_0 = Kd1 x_p (else the open loop u_0 = 0)
    r: np.ndarray


#: form -> (serial kernel, block kernel)
_KERNELS: dict[type, tuple[Any, Any]] = {IndirectForm: (_indirect_serial, _indirect_block),
                                         DirectForm: (_direct_serial, _direct_block)}


# --- the kernels' work arrays, made in Python: the kernels run without numba's runtime and cannot
# allocate (see ilc_control.sim.kernel) ---

def indirect_serial_work(n: int, m: int, p: int, T: int) -> tuple:
    """The work arrays of the indirect serial kernel, zero: the state rows S (5, n), the output rows
    (2, p), and the law's per-sample histories."""
    S, Yw, sq = np.zeros((5, n)), np.zeros((2, p)), np.zeros(1)
    return S, Yw, np.zeros((1, m)), sq, np.zeros((T, m)), np.zeros((T, p)), np.zeros((T, p))


def direct_serial_work(n: int, m: int, p: int, T: int) -> tuple:
    """The work arrays of the direct serial kernel, as :func:`indirect_serial_work`."""
    S, Yw, sq = np.zeros((5, n)), np.zeros((2, p)), np.zeros(1)
    return (S, Yw, sq, np.zeros((T, m)), np.zeros((T, m)), np.zeros((T, n)), np.zeros((T, n)),
            np.zeros((T, p)), np.zeros((T, p)), np.zeros((1, m)), np.zeros((T, m)))


def _block_common(n: int, m: int, p: int, nd: int, T: int, Mb: int) -> tuple:
    S, Yw, hist, dd = np.zeros((6, n, Mb)), np.zeros((2, p, Mb)), np.zeros((T, m, Mb)), np.zeros((T, nd, Mb))
    kap, sq, bad, dead = np.zeros((T, Mb)), np.zeros(Mb), np.zeros(Mb, dtype=np.bool_), np.full(Mb, -1)
    return S, Yw, hist, dd, kap, sq, bad, dead, np.zeros((T, p, Mb)), np.zeros((4, Mb), dtype=np.uint64)


def indirect_block_work(n: int, m: int, p: int, nd: int, T: int, Mb: int) -> tuple:
    """The work arrays of the indirect block kernel for Mb realisations, initialised (zeros; no
    realisation dead). Made here because the kernels run without numba's runtime (see the module's
    text)."""
    S, Yw, hist, dd, kap, sq, bad, dead, e_prev, state = _block_common(n, m, p, nd, T, Mb)
    return (S, Yw, np.zeros((m, Mb)), np.zeros((nd, Mb)), hist, np.zeros((T, p, Mb)), e_prev, kap,
            np.zeros(Mb), dd, sq, bad, dead, state)


def direct_block_work(n: int, m: int, p: int, nd: int, T: int, Mb: int) -> tuple:
    """The work arrays of the direct block kernel, as :func:`indirect_block_work`."""
    S, Yw, hist, dd, kap, sq, bad, dead, e_prev, state = _block_common(n, m, p, nd, T, Mb)
    return (S, Yw, hist, np.zeros((T, m, Mb)), np.zeros((T, n, Mb)), np.zeros((T, n, Mb)), e_prev,
            np.zeros((T, p, Mb)), kap, dd, np.zeros((n, Mb)), np.zeros((m, Mb)), sq, bad, dead, state,
            np.zeros((T, m, Mb)))


#: form -> (serial kernel's work arrays, block kernel's work arrays): functions of the dimensions
_WORK: dict[type, tuple[Any, Any]] = {IndirectForm: (indirect_serial_work, indirect_block_work),
                                      DirectForm: (direct_serial_work, direct_block_work)}


def kernels_of(form: Any) -> tuple[Any, Any]:
    """The (serial, block) kernels that run ``form``."""
    return _KERNELS[type(form)]


def work_of(form: Any) -> tuple[Any, Any]:
    """The functions making the (serial, block) kernels' work arrays for ``form``:
    ``serial(n, m, p, T)`` and ``block(n, m, p, nd, T, rows)``."""
    return _WORK[type(form)]


def check_kernel_arguments() -> None:
    """Every kernel's leading parameters are its form's fields, in order (a ``ValueError`` says where not)."""
    for form, kernels in _KERNELS.items():
        fields = list(getattr(form, "_fields"))
        for kernel in kernels:
            fn = getattr(kernel, "py_func", kernel)         # the Python function behind numba's dispatcher
            names = list(inspect.signature(fn).parameters)[:len(fields)]
            if names != fields:
                raise ValueError(f"{fn.__name__}: its leading parameters {names} are not the fields of"
                                 f" {form.__name__} {fields}")
