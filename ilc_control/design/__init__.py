"""LMI designs: Theorem 1 (inner loop), Theorems 2-4 (indirect PD ILC), (66)/(68)/(70) (direct ILC).

Every design returns a :class:`Design`: the law, the certified level, the certificate,
the independent checks, the solver's status and warnings, and the time taken.
"""

from .codesign import CoDesign, codesign_indirect
from .common import W_BOUND
from .delay_range import RangeDesign, design_over_delays
from .delay_tradeoff import DelayTradeoff, delay_tradeoff
from .direct import design_direct_ilc
from .indirect import design_indirect_ilc
from .inner import design_inner_loop
from .joint import JointDesign, joint_design
from .result import Design
from .tradeoff import Tradeoff, tradeoff

__all__ = ["CoDesign", "DelayTradeoff", "Design", "JointDesign", "RangeDesign", "Tradeoff", "W_BOUND", "codesign_indirect",
           "delay_tradeoff", "design_direct_ilc", "design_indirect_ilc", "design_inner_loop", "design_over_delays",
           "joint_design", "tradeoff"]
