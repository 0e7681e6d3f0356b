"""Analysis of given gains: certificates for the loop that runs (:mod:`.robust`), stability along
the trial of the paper's delay-free model (spectral, frequency, Lyapunov (30)), the finite-trial
(lifted) view, and the H-infinity norm of the designs' checks."""

from .delay import DelayVerdict, learning_map, lifted_error_map, lifted_radius
from .delay_robust import SmallGainVerdict, lifted_small_gain
from .moving_delay import MovingDelayTest, moving_delay_test
from .margin import DelayMargin, delay_margin
from .per_delay import PerDelayCertificate, certify_per_delay
from .estimate import DelayEstimate, estimate_delay
from .hinf import hinf_norm
from .lyapunov import lyapunov_test
from .robust import RobustCertificate
from .certificates import certify
from .radii import certified_radius, destabilising_radius, stabilisability_radius
from .rate import Rate, certified_rate
from .stability import (PointAnalysis, StabilityReport, TrialConvergence, analyse_xi, finite_trial_convergence,
                        stability_along_trial, trial_convergence)

__all__ = ["DelayMargin", "PerDelayCertificate", "certify_per_delay", "DelayVerdict", "SmallGainVerdict", "lifted_small_gain", "MovingDelayTest", "moving_delay_test", "delay_margin", "learning_map", "lifted_error_map", "lifted_radius", "DelayEstimate", "estimate_delay",
           "RobustCertificate", "Rate", "certify", "certified_radius", "certified_rate", "destabilising_radius", "stabilisability_radius",
           "hinf_norm", "lyapunov_test", "PointAnalysis", "StabilityReport", "analyse_xi",
           "finite_trial_convergence", "stability_along_trial", "TrialConvergence", "trial_convergence"]
