"""Type declarations of the names ``ilc_control`` loads lazily (see ``__init__.py``)."""

from . import analysis as analysis

from .paper import cases as cases
from . import design as design
from . import deploy as deploy
from . import laws as laws
from . import lmi as lmi
from .sim import metrics as metrics
from . import model as model
from . import paper as paper
from . import plot as plot
from .model import signals as signals
from . import sim as sim
from . import sweep as sweep

from .analysis.lyapunov import lyapunov_test as lyapunov_test
from .analysis.robust import RobustCertificate as RobustCertificate
from .analysis.radii import certified_radius as certified_radius
from .analysis.rate import Rate as Rate
from .analysis.rate import certified_rate as certified_rate
from .analysis.certificates import certify as certify
from .analysis.radii import destabilising_radius as destabilising_radius
from .analysis.radii import stabilisability_radius as stabilisability_radius
from .analysis.stability import finite_trial_convergence as finite_trial_convergence
from .analysis.stability import stability_along_trial as stability_along_trial
from .analysis.stability import trial_convergence as trial_convergence
from .design.direct import design_direct_ilc as design_direct_ilc
from .design.indirect import design_indirect_ilc as design_indirect_ilc
from .design.inner import design_inner_loop as design_inner_loop
from .design.result import Design as Design
from .design.tradeoff import Tradeoff as Tradeoff
from .design.tradeoff import tradeoff as tradeoff
from .design.codesign import CoDesign as CoDesign
from .design.codesign import codesign_indirect as codesign_indirect
from .design.joint import JointDesign as JointDesign
from .design.joint import joint_design as joint_design
from .laws import DirectGains as DirectGains
from .laws import IndirectGains as IndirectGains
from .laws.base import law_from_dict as law_from_dict
from .laws.direct import DirectLaw as DirectLaw
from .laws.forms import inner_closed_loop as inner_closed_loop
from .laws.forms import lifted_map as lifted_map
from .laws.forms import repetitive_form as repetitive_form
from .laws.indirect import IndirectLaw as IndirectLaw
from .laws.indirect import InnerLaw as InnerLaw
from .model.plant import add_input_delay as add_input_delay
from .model.plant import plant_from_tf as plant_from_tf
from .deploy.experiment import Experiment as Experiment
from .deploy.plants import Plant as Plant
from .deploy.plants import plant_from_functions as plant_from_functions
from .deploy.trial_delays import plant_with_trial_delays as plant_with_trial_delays
from .deploy.runtime import Runtime as Runtime
from .deploy.export import export_controller as export_controller
from .model.process import BatchProcess as BatchProcess
from .model.signals import Disturbance as Disturbance
from .model.uncertainty import NormBoundedUncertainty as NormBoundedUncertainty
from .model.uncertainty import kappa_grid as kappa_grid
from .paper.reproduce import reproduce as reproduce
from ._validation import set_memory_limit as set_memory_limit
from ._progress import set_progress as set_progress
from .sim.loop import DirectILCLoop as DirectILCLoop
from .sim.loop import ILCLoop as ILCLoop
from .sim.results import TrialResult as TrialResult
from .sweep.grid import Sweep as Sweep
from .sweep.result import SweepResult as SweepResult
from .analysis.margin import DelayMargin as DelayMargin
from .design.delay_range import RangeDesign as RangeDesign
from .design.delay_range import design_over_delays as design_over_delays
from .design.delay_tradeoff import DelayTradeoff as DelayTradeoff
from .design.delay_tradeoff import delay_tradeoff as delay_tradeoff
from .analysis.margin import delay_margin as delay_margin
from .analysis.per_delay import PerDelayCertificate as PerDelayCertificate
from .analysis.per_delay import certify_per_delay as certify_per_delay
from .analysis.estimate import DelayEstimate as DelayEstimate
from .analysis.estimate import estimate_delay as estimate_delay
from .exceptions import (CertificateError as CertificateError, DelayMismatchError as DelayMismatchError,
                         UnsafeCommandError as UnsafeCommandError,
                         InsufficientDataError as InsufficientDataError, DesignError as DesignError,
                         DimensionError as DimensionError, NumericalFailureError as NumericalFailureError,
                         DivergenceWarning as DivergenceWarning, ModelWarning as ModelWarning,
                         SlowSolveWarning as SlowSolveWarning, Status as Status,
                         StrictlyInfeasibleError as StrictlyInfeasibleError,
                         InaccurateSolutionWarning as InaccurateSolutionWarning,
                         InfeasibleDesignError as InfeasibleDesignError,
                         NotDiscreteTimeError as NotDiscreteTimeError,
                         SolverNotAvailableError as SolverNotAvailableError,
                         TooLargeError as TooLargeError, StoreError as StoreError,
                         StoreTamperedError as StoreTamperedError,
                         StoreLockedError as StoreLockedError, StoreWarning as StoreWarning)

__version__: str
__all__: list[str]
