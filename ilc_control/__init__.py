"""ilc-control: robust LMI-designed iterative learning control for batch processes with input delay.

A companion to python-control: models are ``control.StateSpace`` objects and
trials come back as ``control.TimeResponseData``.

Layers (a module imports only those before it): exceptions, _validation ->
uncertainty -> plant -> signals -> gains -> cases -> composite, closedloop ->
simulate -> metrics -> results -> loop -> lmi (the only PICOS user) -> repetitive ->
synthesis -> claims, report, figures, reproduce -> plot (matplotlib, on demand) ->
__main__. (repetitive runs its optional Lyapunov LMI through lmi; synthesis calls
repetitive for its independent checks.)

Names are loaded on first use (PEP 562), so ``import ilc_control`` imports neither
PICOS nor matplotlib, nor python-control (which imports matplotlib itself): the
command line and a user who only wants, say, the case data pay for what they use.
"""

import importlib

from .exceptions import (CertificateError, DimensionError, InaccurateSolutionWarning,
                         InfeasibleDesignError, NotDiscreteTimeError, SolverNotAvailableError)

__version__ = "0.1.0"

# public name -> module that defines it
_LAZY = {
    "BatchProcess": "plant",
    "add_input_delay": "plant",
    "plant_from_tf": "plant",
    "NormBoundedUncertainty": "uncertainty",
    "Disturbance": "signals",
    "IndirectGains": "gains",
    "DirectGains": "gains",
    "inner_closed_loop": "closedloop",
    "ILCLoop": "loop",
    "DirectILCLoop": "loop",
    "TrialResult": "results",
    "repetitive_form": "repetitive",
    "stability_along_trial": "repetitive",
    "design_inner_loop": "synthesis",
    "design_indirect_ilc": "synthesis",
    "design_direct_ilc": "synthesis",
}
_SUBMODULES = ("cases", "metrics", "signals", "plot", "simulate", "closedloop", "uncertainty",
               "plant", "gains", "loop", "results", "repetitive", "synthesis", "lmi")

__all__ = sorted(
    list(_LAZY) + ["cases", "metrics", "signals", "CertificateError", "DimensionError",
                   "InaccurateSolutionWarning", "InfeasibleDesignError", "NotDiscreteTimeError",
                   "SolverNotAvailableError"])


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'ilc_control' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
