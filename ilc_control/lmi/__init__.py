"""The LMI layer: the only part of ilc_control that imports PICOS (and, through it, CVXOPT)."""

from .blocks import NumericOps, PicosOps
from .program import (Certificate, LMIProgram, LMISolution, MAX_ITERATIONS, available_solvers,
                      import_picos)
from .size import LMISize, lmi_size

__all__ = ["Certificate", "LMIProgram", "LMISize", "LMISolution", "MAX_ITERATIONS", "NumericOps", "PicosOps",
           "available_solvers", "import_picos", "lmi_size"]
