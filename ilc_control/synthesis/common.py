"""Shared pieces of the designs: process and radius checks, the H-infinity check, the W bound."""

import control as ct
import numpy as np

from .._validation import as_positive_float
from ..exceptions import CertificateError
from ..composite import Composite
from ..plant import BatchProcess

__all__ = ["Composite", "radius_of", "ilc_radius", "check_process", "require_checks", "hinf_norm", "W_BOUND"]

#: Upper bound on the Lyapunov-type variables (ERRATA A9); reported when active.
W_BOUND = 1e4


def check_process(process):
    if not isinstance(process, BatchProcess):
        raise TypeError(f"process: expected a BatchProcess, got {type(process).__name__}")
    return process


def radius_of(process, radius, robust=True):
    """The uncertainty radius a design uses: the process's own unless given (ERRATA A10)."""
    if not robust:
        return 0.0
    if radius is None:
        return process.radius
    r = as_positive_float("radius", radius, allow_zero=True)
    if r > 0 and process.uncertainty is None:
        raise ValueError("radius: this process has no uncertainty description (D, Fa, Fb)")
    return r


def ilc_radius(process, disturbance, radius, nominal_hint):
    """Radius of an ILC design: 0 for the nominal LMI (disturbance "none"), else the process's own."""
    if disturbance == "none":
        if radius not in (None, 0, 0.0):
            raise ValueError(f"radius: {nominal_hint}")
        return 0.0
    return radius_of(process, radius)


def require_checks(checks, name):
    """A certified design whose independent checks fail is not a design."""
    if not all(checks.values()):
        failed = ", ".join(k for k, ok in checks.items() if not ok)
        raise CertificateError(f"{name}: the certified design fails its independent checks: {failed}",
                               status="check failed")


def hinf_norm(sys):
    """True H-infinity norm of a discrete StateSpace by python-control (inf if unstable)."""
    if np.max(np.abs(np.linalg.eigvals(sys.A))) >= 1:
        return np.inf
    return float(ct.norm(sys, "inf", tol=1e-9))
