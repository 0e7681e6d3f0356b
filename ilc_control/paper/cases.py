"""The paper's case study: injection-molding nozzle pressure (Section 5).

Everything here is data transcribed from the paper, with the place it comes from.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_int, choice
from ..laws import DirectLaw, IndirectLaw
from ..model import BatchProcess, NormBoundedUncertainty, filtered_reference, plant_from_tf

__all__ = ["injection_molding", "paper_gains", "PAPER_LEVELS", "PLANT_NUM", "PLANT_DEN"]

#: P(z^-1) of Section 5, ascending powers of z^-1: (1.2390 z^-1 - 0.9282 z^-2) / (1 - 1.607 z^-1 + 0.6086 z^-2).
PLANT_NUM = (0.0, 1.2390, -0.9282)
PLANT_DEN = (1.0, -1.607, 0.6086)


def injection_molding(tau: int = 4, alpha: int = 200) -> BatchProcess:
    """The nozzle-pressure batch process (58) with the uncertainty and reference of Section 5.

    ``Bd = [1, 0]^T``; ``D = I``, ``Fa = [[0.08, 0], [0.08, 0]]``, ``Fb = [0.1, 0.14]^T``,
    ``Delta = kappa I`` with ``kappa`` in [-0.5, 0.5] (radius 0.5, ERRATA A10);
    reference (59) through the prefilter Gf from rest (ERRATA C2).

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.injection_molding(tau=4)
    >>> proc.radius, proc.reference_level
    (0.5, 300.0)
    """
    tau = as_int("tau", tau, minimum=0)
    alpha = as_int("alpha", alpha, minimum=2)
    unc = NormBoundedUncertainty(
        D=np.eye(2), Fa=[[0.08, 0.0], [0.08, 0.0]], Fb=[[0.1], [0.14]], radius=0.5)
    return BatchProcess(
        plant=plant_from_tf(PLANT_NUM, PLANT_DEN),
        Bd=[[1.0], [0.0]],
        tau=tau,
        alpha=alpha,
        reference=filtered_reference(alpha),
        uncertainty=unc,
        name=f"injection molding, tau={tau}",
    )


_GAINS: dict[tuple[int, str], IndirectLaw | DirectLaw] = {
    (1, "direct"): DirectLaw(
        Ld=[1.4021, -0.4633], Kd1=[-1.2286, -0.7253], Kd2=0.5735, Kd3=0.4089,
        source="Section 5, Case 1, law (60) designed by (66)-(67)"),
    (1, "indirect"): IndirectLaw(
        L=[1.3762, -0.9085], K1=1.0637, K2=[-0.0048, -0.5203], K3=0.7335, K4=0.5930,
        source="Section 5, Case 1, (22) and Theorem 2"),
    (2, "direct"): DirectLaw(
        Ld=[0.0580, 0.0506], Kd1=[-0.5892, 0.0750], Kd2=0.4148, Kd3=0.3589,
        source="Section 5, Case 2, law (60) designed by (68)-(69)"),
    (2, "indirect"): IndirectLaw(
        L=[1.5065, -0.5394], K1=0.8710, K2=[0.2059, -0.6992], K3=0.2799, K4=0.2665,
        source="Section 5, Case 2, Theorem 1 (14) and Theorem 3"),
    (3, "direct"): DirectLaw(
        Ld=[0.7617, -0.6018], Kd1=[-1.3507, -0.8744], Kd2=0.8200, Kd3=0.8019,
        source="Section 5, Case 3, law (60) designed by (70)-(71)"),
    (3, "indirect"): IndirectLaw(
        L=[1.5065, -0.5394], K1=0.8710, K2=[0.2059, -0.6992], K3=0.2548, K4=0.2545,
        source="Section 5, Case 3, Theorem 1 (14) and Theorem 4"),
}

#: Performance levels the paper reports, by case (Section 5).
PAPER_LEVELS = {
    2: {"gamma_c": 5.2622e-5},
    3: {"gamma_c": 5.2622e-5, "gamma_d": 110.7080, "gamma": 32.1822},
}


def paper_gains(case: int, law: str) -> IndirectLaw | DirectLaw:
    """The gains published for Case 1, 2 or 3 and law ``"indirect"`` or ``"direct"``.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> g = ilc.cases.paper_gains(1, "indirect")
    >>> float(g.K1[0, 0]), g.source
    (1.0637, 'Section 5, Case 1, (22) and Theorem 2')
    """
    if case not in (1, 2, 3) or isinstance(case, bool):
        raise ValueError(f"case: expected 1, 2 or 3, got {case!r}")
    choice("law", law, ("indirect", "direct"))
    return _GAINS[(case, law)]
