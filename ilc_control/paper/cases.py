"""The case studies: the paper's injection-molding nozzle pressure (Section 5), a 2 x 2 batch reactor,
and a nonlinear batch reactor (:mod:`.consecutive`).

The injection-molding data are transcribed from the paper, with the place each comes from. The
batch reactor is not in the paper: it is the coupled two-input, two-output process the toolbox
is tested on beyond the paper's single loop; its source is cited in :func:`batch_reactor`.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .._validation import as_int, as_positive_float, choice
from ..laws import DirectLaw, IndirectLaw
from ..model import BatchProcess, NormBoundedUncertainty, filtered_reference, plant_from_tf
from .consecutive import ReactorCase, consecutive_reactor, consecutive_reactor_case

__all__ = ["consecutive_reactor", "consecutive_reactor_case", "ReactorCase", "injection_molding", "paper_gains",
           "PAPER_LEVELS", "PLANT_NUM", "PLANT_DEN", "batch_reactor", "REACTOR_A", "REACTOR_B", "REACTOR_C"]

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
        disturbance_amplitude=10.0,     # Section 5: d = 10 sin(t) (Case 2), plus U[-5, 5] (Case 3)
        disturbance_bound=5.0,
    )


#: The linearised batch reactor, continuous time, ``dx/dt = A x + B u``, ``y = C x`` (deviation
#: variables; time in seconds), as given by G. C. Walsh and H. Ye, "Scheduling of networked control
#: systems", IEEE Control Systems Magazine 21(1), 57-65, 2001. The same A is example 1 of section 4
#: of J. Kautsky, N. K. Nichols and P. Van Dooren, "Robust pole assignment in linear state
#: feedback", International Journal of Control 41(5), 1129-1155, 1985.
REACTOR_A = ((1.38, -0.2077, 6.715, -5.676),
             (-0.5814, -4.29, 0.0, 0.675),
             (1.067, 4.273, -6.654, 5.893),
             (0.048, 4.273, 1.343, -2.104))
REACTOR_B = ((0.0, 0.0), (5.679, 0.0), (1.136, -3.146), (1.136, 0.0))
REACTOR_C = ((1.0, 0.0, 1.0, -1.0), (0.0, 1.0, 0.0, 0.0))


def batch_reactor(tau: int = 2, alpha: int = 100, Ts: float = 0.1) -> BatchProcess:
    """A coupled 2 x 2 batch process: the unstable batch reactor of Rosenbrock's benchmark.

    The continuous model (:data:`REACTOR_A`, :data:`REACTOR_B`, :data:`REACTOR_C`; Walsh and Ye,
    IEEE Control Systems Magazine 21(1), 2001) is sampled with a zero-order hold every ``Ts``
    seconds by python-control (``Ts = 0.1``: poles 1.22, 1.006, 0.60, 0.42; two unstable). The
    two inputs act on both outputs (``C B`` is nearly anti-diagonal), so neither loop can be
    designed alone. What is not in the source is chosen here, and can be replaced with
    ``dataclasses.replace``:

    * uncertainty: ``D = I``, ``Fa = 0.05 A``, ``Fb = 0.1 B`` (of the sampled model), radius 0.3:
      A off by a factor of up to +-1.5 % and B by up to +-3 %, varying in time;
    * disturbance: through ``Bd = 0.01 b1`` (``b1`` the first column of B), a load on the first
      input: the toolbox's ``10 sin(t)`` becomes ``0.1 sin(t)`` there;
    * reference over ``t = 0..alpha``: ``r1 = 1 - cos(pi t / alpha)``, ``r2 = sin(pi t / alpha)``,
      both from rest.

    Examples
    --------
    >>> import ilc_control as ilc
    >>> proc = ilc.cases.batch_reactor()
    >>> proc.n_outputs, proc.n_inputs, proc.n_states, proc.tau
    (2, 2, 4, 2)
    """
    tau = as_int("tau", tau, minimum=0)
    alpha = as_int("alpha", alpha, minimum=2)
    Ts = as_positive_float("Ts", Ts)
    sampled = ct.ss(np.array(REACTOR_A), np.array(REACTOR_B), np.array(REACTOR_C), np.zeros((2, 2))).sample(
        Ts, method="zoh")
    A, B = np.asarray(sampled.A), np.asarray(sampled.B)
    plant = ct.ss(A, B, np.array(REACTOR_C), np.zeros((2, 2)), Ts)
    t = np.arange(alpha + 1)
    reference = np.vstack([1 - np.cos(np.pi * t / alpha), np.sin(np.pi * t / alpha)])
    unc = NormBoundedUncertainty(D=np.eye(4), Fa=0.05 * A, Fb=0.1 * B, radius=0.3)
    return BatchProcess(plant=plant, Bd=0.01 * B[:, :1], tau=tau, alpha=alpha, reference=reference,
                        uncertainty=unc, name=f"batch reactor, tau={tau}", disturbance_amplitude=10.0,
                        disturbance_bound=5.0)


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
