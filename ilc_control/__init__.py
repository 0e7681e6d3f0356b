"""ilc-control: robust LMI-designed iterative learning control for batch processes with input delay.

A companion to python-control: models are ``control.StateSpace`` objects and
trials come back as ``control.TimeResponseData``.

Layers (a module imports only those before it): exceptions, _validation ->
uncertainty -> plant -> signals -> gains -> cases -> closedloop -> simulate ->
metrics -> results -> loop -> plot (matplotlib, imported on demand) -> __main__.
Importing this package imports neither PICOS nor matplotlib.
"""

from . import cases, metrics, signals
from .closedloop import inner_closed_loop
from .exceptions import (CertificateError, DimensionError, InaccurateSolutionWarning,
                         InfeasibleDesignError, NotDiscreteTimeError, SolverNotAvailableError)
from .gains import DirectGains, IndirectGains
from .loop import DirectILCLoop, ILCLoop
from .plant import BatchProcess, add_input_delay, plant_from_tf
from .results import TrialResult
from .signals import Disturbance
from .uncertainty import NormBoundedUncertainty

__version__ = "0.1.0"

__all__ = [
    "BatchProcess", "CertificateError", "DimensionError", "DirectGains", "DirectILCLoop",
    "Disturbance", "ILCLoop", "InaccurateSolutionWarning", "IndirectGains",
    "InfeasibleDesignError", "NormBoundedUncertainty", "NotDiscreteTimeError",
    "SolverNotAvailableError", "TrialResult", "add_input_delay", "cases", "inner_closed_loop",
    "metrics", "plant_from_tf", "signals",
]
