"""ilc-control: robust LMI-designed iterative learning control for batch processes with input delay.

A companion to python-control: models are ``control.StateSpace`` objects and
trials come back as ``control.TimeResponseData``.

The package is laid out by role; a module imports only from its own layer or the ones
before it (``tests/test_layout.py`` checks this):

``exceptions``, ``_validation`` -> ``plot`` (matplotlib only) -> ``model`` (plant, delay,
uncertainty, signals, BatchProcess) -> ``laws`` (the law objects and every system built
from them) -> ``sim`` (the compiled kernel, results, metrics, the ILC loops) -> ``lmi``
(the only PICOS user) -> ``analysis`` (stability along the trial, Lyapunov test,
H-infinity norm) -> ``design`` (the LMI designs and their one result type) -> ``sweep`` (design-and-certify maps over a grid, on a
process pool or a dask cluster) -> ``paper``
(the case study, published gains, claims, report, figures, reproduce) -> ``__main__``.

Names are loaded on first use (PEP 562), so ``import ilc_control`` imports neither
PICOS nor matplotlib, nor python-control (which imports matplotlib itself): the
command line and a user who only wants, say, the case data pay for what they use.
``__init__.pyi`` declares the same names for type checkers and IDEs.
"""

import importlib

from .exceptions import (CertificateError, DelayMismatchError, DesignError, DimensionError, DivergenceWarning,
                         InsufficientDataError,
                         InaccurateSolutionWarning, InfeasibleDesignError, ModelWarning, NotDiscreteTimeError,
                         SlowSolveWarning, Status, StrictlyInfeasibleError,
                         NumericalFailureError, SolverNotAvailableError, StoreError, StoreLockedError,
                         StoreTamperedError, StoreWarning, TooLargeError, UnsafeCommandError)

__version__ = "0.1.0"

# public name -> module that defines it
_LAZY = {
    "BatchProcess": "model.process",
    "add_input_delay": "model.plant",
    "plant_from_tf": "model.plant",
    "NormBoundedUncertainty": "model.uncertainty",
    "kappa_grid": "model.uncertainty",
    "Disturbance": "model.signals",
    "InnerLaw": "laws.indirect",
    "IndirectLaw": "laws.indirect",
    "DirectLaw": "laws.direct",
    "IndirectGains": "laws",
    "DirectGains": "laws",
    "law_from_dict": "laws.base",
    "inner_closed_loop": "laws.forms",
    "repetitive_form": "laws.forms",
    "lifted_map": "laws.forms",
    "ILCLoop": "sim.loop",
    "DirectILCLoop": "sim.loop",
    "TrialResult": "sim.results",
    "Runtime": "deploy.runtime",
    "Experiment": "deploy.experiment",
    "Plant": "deploy.plants",
    "plant_from_functions": "deploy.plants",
    "plant_with_trial_delays": "deploy.trial_delays",
    "export_controller": "deploy.export",
    "stability_along_trial": "analysis.stability",
    "finite_trial_convergence": "analysis.stability",
    "trial_convergence": "analysis.stability",
    "lyapunov_test": "analysis.lyapunov",
    "certify": "analysis.certificates",
    "delay_margin": "analysis.margin",
    "DelayMargin": "analysis.margin",
    "certify_per_delay": "analysis.per_delay",
    "PerDelayCertificate": "analysis.per_delay",
    "estimate_delay": "analysis.estimate",
    "DelayEstimate": "analysis.estimate",
    "certified_radius": "analysis.radii",
    "certified_rate": "analysis.rate",
    "Rate": "analysis.rate",
    "destabilising_radius": "analysis.radii",
    "stabilisability_radius": "analysis.radii",
    "RobustCertificate": "analysis.robust",
    "Design": "design.result",
    "design_inner_loop": "design.inner",
    "design_indirect_ilc": "design.indirect",
    "design_direct_ilc": "design.direct",
    "design_over_delays": "design.delay_range",
    "delay_tradeoff": "design.delay_tradeoff",
    "DelayTradeoff": "design.delay_tradeoff",
    "RangeDesign": "design.delay_range",
    "tradeoff": "design.tradeoff",
    "Tradeoff": "design.tradeoff",
    "codesign_indirect": "design.codesign",
    "CoDesign": "design.codesign",
    "joint_design": "design.joint",
    "JointDesign": "design.joint",
    "Sweep": "sweep.grid",
    "SweepResult": "sweep.result",
    "reproduce": "paper.reproduce",
    "set_memory_limit": "_validation",
    "set_progress": "_progress",
}
# public submodule name -> module path (the first four are shorthands kept from the flat layout)
_SUBMODULES = {
    "cases": "paper.cases",
    "metrics": "sim.metrics",
    "signals": "model.signals",
    "plot": "plot",
    "model": "model",
    "laws": "laws",
    "sim": "sim",
    "lmi": "lmi",
    "analysis": "analysis",
    "design": "design",
    "deploy": "deploy",
    "sweep": "sweep",
    "paper": "paper",
}
_EXCEPTIONS = ["CertificateError", "DelayMismatchError", "InsufficientDataError", "DesignError", "DimensionError", "DivergenceWarning", "InaccurateSolutionWarning",
               "InfeasibleDesignError", "ModelWarning", "SlowSolveWarning", "Status", "StrictlyInfeasibleError", "NotDiscreteTimeError", "NumericalFailureError",
               "SolverNotAvailableError", "StoreError", "StoreLockedError", "StoreTamperedError", "StoreWarning",
               "TooLargeError", "UnsafeCommandError"]

__all__ = sorted(list(_LAZY) + list(_SUBMODULES) + _EXCEPTIONS)


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{_SUBMODULES[name]}", __name__)
    else:
        raise AttributeError(f"module 'ilc_control' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
