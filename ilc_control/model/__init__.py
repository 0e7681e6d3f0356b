"""Batch-process models: the plant from P(z^-1), input delay, uncertainty (4), signals, BatchProcess."""

from .plant import add_input_delay, plant_from_tf, require_discrete
from .process import BatchProcess
from .signals import DISTURBANCE_KINDS, Disturbance, filtered_reference, make_disturbance
from .uncertainty import UNCERTAINTY_MODES, NormBoundedUncertainty, kappa_grid

__all__ = ["BatchProcess", "add_input_delay", "plant_from_tf", "require_discrete", "Disturbance",
           "DISTURBANCE_KINDS", "filtered_reference", "make_disturbance", "NormBoundedUncertainty",
           "UNCERTAINTY_MODES", "kappa_grid"]
