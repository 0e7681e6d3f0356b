"""One vocabulary of design objectives, shared by every design function, each accepting its part of it.

====================  ===============================================================================
``"feasible"``        the LMIs' feasibility problem, the margin maximised (Theorems 2-4 as written)
``"gamma"``           the smallest certified H-infinity level from d to e_r (Theorem 1)
``"rate"``            the fastest certified trial-to-trial rate over the uncertainty ball
``"nominal_rate"``    certified over the ball, the fastest rate on the model itself
``"radius"``          the largest certified uncertainty radius
====================  ===============================================================================
"""

from __future__ import annotations

from typing import Any, Literal

__all__ = ["Objective", "OBJECTIVES", "check_objective_name", "INNER", "LEARNING", "JOINT", "CODESIGN"]

Objective = Literal["feasible", "gamma", "rate", "nominal_rate", "radius"]

#: every objective, with what it asks for
OBJECTIVES: dict[str, str] = {
    "feasible": "the LMIs' feasibility problem, the margin maximised",
    "gamma": "the smallest certified H-infinity level from d to e_r",
    "rate": "the fastest certified trial-to-trial rate over the uncertainty ball",
    "nominal_rate": "certified over the ball, the fastest rate on the model itself",
    "radius": "the largest certified uncertainty radius",
}

#: what each design function accepts
INNER = ("gamma", "radius")                                  # design_inner_loop
LEARNING = ("feasible", "rate", "nominal_rate", "radius")    # design_indirect_ilc, design_direct_ilc
JOINT = ("radius", "rate")                                   # joint_design
CODESIGN = ("rate", "nominal_rate", "radius")                # codesign_indirect


def check_objective_name(objective: Any, accepted: tuple[str, ...], where: str) -> str:
    """``objective`` if ``where`` accepts it, else a ``ValueError`` naming what it accepts (and, for a name of
    the vocabulary it does not take, what that name asks for elsewhere)."""
    if isinstance(objective, str) and objective in accepted:
        return objective
    valid = ", ".join(repr(o) for o in accepted)
    if isinstance(objective, str) and objective in OBJECTIVES:
        raise ValueError(f"objective: {where} accepts {valid}; {objective!r} ({OBJECTIVES[objective]}) is another"
                         " function's")
    raise ValueError(f"objective: expected one of {valid} for {where}, got {objective!r}")
