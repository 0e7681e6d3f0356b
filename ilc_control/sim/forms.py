"""A law in the kernels' form: one named structure per law, whose fields are the kernels' leading
arguments in their order, and the kernels that run it.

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

__all__ = ["IndirectForm", "DirectForm", "kernels_of", "check_kernel_arguments"]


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
    """The direct law (60): observer, predictor, ``u_k = u_k-1 + Kd1 x_p + Kd2 (x_p - x_p,k-1) + Kd3 e``."""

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
    Atau: np.ndarray
    Phi: np.ndarray
    AtL: np.ndarray
    feedback0: bool                 # trial 0 runs u_0 = Kd1 x_p (else the open loop u_0 = 0)
    r: np.ndarray


#: form -> (serial kernel, block kernel)
_KERNELS: dict[type, tuple[Any, Any]] = {IndirectForm: (_indirect_serial, _indirect_block),
                                         DirectForm: (_direct_serial, _direct_block)}


def kernels_of(form: Any) -> tuple[Any, Any]:
    """The (serial, block) kernels that run ``form``."""
    return _KERNELS[type(form)]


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
