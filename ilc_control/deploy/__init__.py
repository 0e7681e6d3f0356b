"""Deployment: what touches a plant. The runtime controller (a law sample by sample, learning between
trials), the experiment (a law trial after trial on any plant, with its store), the plant adapters and
the watch on the plant's delay; the law within a cycle exported for a machine's controller, and a machine
over OPC UA (simulated, or a real one's nodes: the ``[machine]`` extra, asyncua, loaded when used). Above
the toolbox's analysis and designs, which it may use; nothing in the simulation layer imports it."""

from .experiment import Experiment
from .export import export_controller
from .machine import SimulatedMachine
from .opcua import OpcUaPlant
from .plants import FunctionPlant, Plant, as_plant, plant_from_functions
from .runtime import Runtime
from .trial_delays import TrialDelayPlant, plant_with_trial_delays
from .watch import DelayFlag, DelayWatch

__all__ = ["DelayFlag", "DelayWatch", "Experiment", "FunctionPlant", "OpcUaPlant", "Plant", "Runtime",
           "SimulatedMachine", "TrialDelayPlant", "as_plant", "export_controller", "plant_from_functions",
           "plant_with_trial_delays"]
