"""Function forms of the laws' methods, accepting a law or a design result that carries one."""

from typing import Any

import control as ct
import numpy as np

from .base import as_law
from .direct import DirectLaw
from .indirect import IndirectLaw, InnerLaw
from .repetitive import RepetitiveProcess

__all__ = ["repetitive_form", "lifted_map", "inner_closed_loop"]


def repetitive_form(process: Any, gains: Any, kappa: float = 0.0, model: str = "delay_free") -> RepetitiveProcess:
    """The repetitive process (28) (indirect law) or (63) (direct law) at a frozen ``Delta = kappa I``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding()
    >>> rp = ilc.repetitive_form(proc, ilc.cases.paper_gains(1, "indirect"))
    >>> rp.Xi.shape
    (6, 6)
    """
    law = as_law(gains, (IndirectLaw, DirectLaw))
    return law.repetitive_form(process, kappa, model=model)


def lifted_map(process: Any, gains: Any, kappa: float = 0.0) -> np.ndarray:
    """The trial-to-trial error map over one finite trial as a matrix: ``e_k+1 = G_T e_k``.

    ``G_T`` is the lower-triangular Toeplitz matrix of the Markov parameters of ``G(z)``
    (``D`` on the diagonal), exact for a Delta repeated on every trial and no disturbance
    change; samples ``t = 0..alpha``.
    """
    return as_law(gains, (IndirectLaw, DirectLaw)).lifted_map(process, kappa)


def inner_closed_loop(process: Any, gains: Any, *, model: str = "causal") -> ct.StateSpace:
    """The nominal inner loop (observer, predictor, K1/K2 law) as a ``control.StateSpace``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> cl = ilc.inner_closed_loop(proc, ilc.cases.paper_gains(1, "indirect"))
    >>> cl.nstates, cl.ninputs, cl.noutputs
    (8, 2, 2)
    """
    return as_law(gains, InnerLaw).closed_loop(process, model=model)
