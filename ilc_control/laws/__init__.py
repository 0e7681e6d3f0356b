"""ILC laws: each law owns its gains and every system built from them.

:class:`InnerLaw` (Theorem 1's inner loop), :class:`IndirectLaw` (inner loop + PD
set-point law (23)), :class:`DirectLaw` (law (60)); their closed loops (causal and
delay-free) as ``control.StateSpace``, repetitive-process forms and lifted maps.
``IndirectGains`` and ``DirectGains`` are the earlier names of the two ILC laws.
"""

from .base import Law, as_law, law_from_dict
from .direct import DirectLaw
from .forms import inner_closed_loop, lifted_map, repetitive_form
from .indirect import MODELS, IndirectLaw, InnerLaw
from .repetitive import RepetitiveProcess

IndirectGains = IndirectLaw
DirectGains = DirectLaw

__all__ = ["Law", "InnerLaw", "IndirectLaw", "DirectLaw", "IndirectGains", "DirectGains", "RepetitiveProcess",
           "MODELS", "as_law", "law_from_dict", "inner_closed_loop", "lifted_map", "repetitive_form"]
