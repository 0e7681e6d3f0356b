"""LMI designs: Theorem 1 (inner loop), Theorems 2-4 (indirect PD ILC), (66)/(68)/(70) (direct ILC)."""

from .direct import DirectILCDesign, design_direct_ilc
from .indirect import IndirectILCDesign, design_indirect_ilc
from .inner import InnerLoopDesign, design_inner_loop, disturbance_loop

__all__ = ["DirectILCDesign", "IndirectILCDesign", "InnerLoopDesign", "design_direct_ilc",
           "design_indirect_ilc", "design_inner_loop", "disturbance_loop"]
