"""The H-infinity norm used by the designs' independent checks and the reproduction."""

import control as ct
import numpy as np

__all__ = ["hinf_norm"]


def hinf_norm(sys: ct.StateSpace) -> float:
    """True H-infinity norm of a discrete StateSpace by python-control (inf if unstable)."""
    if np.max(np.abs(np.linalg.eigvals(sys.A))) >= 1:
        return np.inf
    return float(ct.norm(sys, "inf", tol=1e-9))
