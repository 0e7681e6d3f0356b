"""Simulation: the compiled trial kernel, the result object, RMS metrics, and the two ILC loops."""

from .loop import DirectILCLoop, ILCLoop
from .results import TrialResult

__all__ = ["ILCLoop", "DirectILCLoop", "TrialResult"]
