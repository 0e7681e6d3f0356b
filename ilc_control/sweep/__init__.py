"""Robustness maps at scale: design, certify and simulate over a grid of processes and designs."""

from .grid import Sweep
from .result import SweepResult

__all__ = ["Sweep", "SweepResult"]
