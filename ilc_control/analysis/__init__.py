"""Analysis of given gains: stability along the trial (spectral, frequency, Lyapunov (30)),
the finite-trial (lifted) view, and the H-infinity norm of the designs' checks."""

from .hinf import hinf_norm
from .lyapunov import lyapunov_test
from .stability import PointAnalysis, StabilityReport, analyse_xi, finite_trial_convergence, stability_along_trial

__all__ = ["hinf_norm", "lyapunov_test", "PointAnalysis", "StabilityReport", "analyse_xi",
           "finite_trial_convergence", "stability_along_trial"]
