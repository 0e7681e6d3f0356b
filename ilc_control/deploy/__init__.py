"""Deployment: what touches a plant. The runtime controller (a law sample by sample, learning between
trials), the experiment (a law trial after trial on any plant, with its store), the plant adapters and
the watch on the plant's delay. Above the toolbox's analysis and designs, which it may use; nothing in
the simulation layer imports it."""

from .experiment import Experiment
from .plants import as_plant
from .runtime import Runtime
from .watch import DelayFlag, DelayWatch

__all__ = ["DelayFlag", "DelayWatch", "Experiment", "Runtime", "as_plant"]
